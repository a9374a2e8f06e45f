"""``grasp_pose=dominant_plane``: a gripper pose from the chosen patch's dominant plane.

The patch's dominant plane (PCA, or RANSAC then PCA on the inliers) gives its centroid ν_C and
orientation γ: the approach axis is the plane normal turned against the camera's line of sight
(the gripper comes from the visible side), the closing axis is the in-plane direction of the
patch's smallest extent (its narrow width), and z completes a right-handed frame.  Patches
wider than the gripper's opening, with too few points, or whose approach would come up
through the support plane are rejected with a :class:`NoResult`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspaff.types import CameraFrame, FloatArray, GripperPose, NoResult, Region
from graspaff_perception.geometry import Plane, finite_points, pca_plane, ransac_plane

STAGE = "extractGraspPose"


@dataclass
class DominantPlaneConfig:
    method: str = "pca"  # pca | ransac (plane fit on the patch)
    ransac_threshold_m: float = 0.004
    max_opening_m: float = 0.09  # PR2 gripper opening
    min_points: int = 10
    min_width_m: float = 0.002  # a patch narrower than this is noise, not a surface
    pre_grasp_offset_m: float = 0.10
    insert_depth_m: float = 0.01  # how far past the surface the grasp point goes
    # Reject approaches that come from below the support: approach · up above this value.
    max_upward_approach: float = 0.3
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    width_percentile: float = 2.0  # robust extent: percentiles (p, 100-p) along the closing axis
    seed: int = 0


class DominantPlane:
    def __init__(self, config: DominantPlaneConfig) -> None:
        if config.method not in ("pca", "ransac"):
            raise ValueError(f"dominant_plane: method must be pca or ransac, not {config.method!r}")
        self.config = config
        self.up = np.asarray(config.up, dtype=np.float64)
        self.up /= np.linalg.norm(self.up)

    def __call__(self, region: Region, frame: CameraFrame) -> GripperPose | NoResult:
        try:
            return self._pose(region, frame)
        except Exception as exc:  # never let an exception escape the stage
            return NoResult(STAGE, "internal error", f"{type(exc).__name__}: {exc}")

    def _fit(self, points: FloatArray) -> Plane | NoResult:
        if self.config.method == "pca":
            return pca_plane(points)
        found = ransac_plane(
            points, self.config.ransac_threshold_m, np.random.default_rng(self.config.seed)
        )
        if found is None:
            return NoResult(STAGE, "no plane", "RANSAC found no plane in the patch")
        return pca_plane(points[found[1]]) if found[1].sum() >= 3 else found[0]

    def _pose(self, region: Region, frame: CameraFrame) -> GripperPose | NoResult:
        c = self.config
        points = finite_points(region.points)
        if len(points) < c.min_points:
            return NoResult(
                STAGE, "patch too small", f"{len(points)} finite points, need {c.min_points}"
            )
        plane = self._fit(points)
        if isinstance(plane, NoResult):
            return plane
        centroid = points.mean(axis=0)
        normal = plane.normal.copy()
        if region.normal is not None and np.all(np.isfinite(region.normal)):
            # regionsFromCloud gives the patch's outward normal: keep the plane's on its side
            if normal @ np.asarray(region.normal, dtype=np.float64) < 0:
                normal = -normal
        else:  # otherwise the outward normal is the one facing the camera
            camera = np.asarray(frame.extrinsics, dtype=np.float64)[:3, 3]
            if normal @ (camera - centroid) < 0:
                normal = -normal
        approach = -normal  # towards the object
        closing = plane.axes[1] - (plane.axes[1] @ approach) * approach
        closing /= np.linalg.norm(closing)
        z = np.cross(approach, closing)
        rotation = np.stack([approach, closing, z], axis=1)
        along = (points - centroid) @ closing
        p = c.width_percentile
        width = float(np.percentile(along, 100 - p) - np.percentile(along, p))
        if width > c.max_opening_m:
            return NoResult(
                STAGE,
                "patch too wide",
                f"width {width * 100:.1f} cm across the closing axis > opening "
                f"{c.max_opening_m * 100:.1f} cm",
            )
        if width < c.min_width_m:
            return NoResult(STAGE, "patch too small", f"width {width * 1000:.1f} mm")
        if approach @ self.up > c.max_upward_approach:
            return NoResult(
                STAGE,
                "faces the support",
                f"approach {np.round(approach, 2).tolist()} comes up through the support",
            )
        position = centroid + c.insert_depth_m * approach
        return GripperPose(
            position=position, rotation=rotation, pre_grasp_offset=c.pre_grasp_offset_m, width=width
        )
