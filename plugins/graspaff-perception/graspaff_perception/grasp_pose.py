"""``grasp_pose=dominant_plane``: an executable gripper pose from the chosen patch.

The patch's dominant plane (PCA, or RANSAC then PCA on the inliers) gives its centroid ν_C and
orientation γ (outward normal: the side facing the camera, i.e. the robot).  From it and the
visible cloud the stage picks one of three grasps, all approached from the robot's side:

* **rim pinch** (a ring-shaped patch: a mug's or bowl's rim): from the top, on the wall nearest
  the robot, closing radially, the pads' lower edge kept on the rim;
* **top grasp**, when the patch faces up, is less than 5 cm tall, lies in the top part of the
  object, is a thin short feature (a handle, a neck), or is so low above the support that a
  side approach would put the fingers into it: approach straight down, closing across the
  object's narrowest horizontal chord at the patch (12 directions scanned on the visible object
  points in the pads' height band), the tool point centred on that chord and kept high enough
  that the closed fingertips stay above the support;
* **side grasp** otherwise: horizontal approach from the robot towards the patch, tilted down
  15° so the forearm stays above the support, closing horizontally across the object at the
  patch's height, the tool point half the object's width behind the visible surface.

The support height comes from a RANSAC plane fitted to the cloud around and below the object
(``support="ransac"``), or from the target's lowest visible point (``support="object"``).  A
grasp whose chord is wider than the gripper opening (minus a margin) is not used; if neither
kind fits, the stage returns ``NoResult("patch too wide")``.  The pre-grasp offset is along the
approach.  Patches with too few points or whose outward normal points down at the support are
rejected.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspaff.registry import ConfigError
from graspaff.types import CameraFrame, FloatArray, GraspScene, GripperPose, NoResult, Region
from graspaff_perception.frames import finite_cloud, grid_cloud
from graspaff_perception.geometry import (
    Plane,
    column_percentiles,
    finite_points,
    median,
    pca_plane,
    percentile,
    ransac_plane,
    row_norms,
)

STAGE = "extractGraspPose"


@dataclass
class DominantPlaneConfig:
    method: str = "pca"  # pca | ransac (plane fit on the patch)
    ransac_threshold_m: float = 0.004
    max_opening_m: float = 0.09  # PR2 gripper opening
    opening_margin_m: float = 0.005  # chords up to max_opening - margin are graspable
    min_points: int = 10
    min_width_m: float = 0.002  # a patch narrower than this is noise, not a surface
    pre_grasp_offset_m: float = 0.10
    insert_depth_m: float = 0.01  # top grasps: how far below the patch's top the tool point goes
    # Reject patches whose outward normal points down (approach · up above this value).
    max_upward_approach: float = 0.3
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    width_percentile: float = 2.0  # robust extent: percentiles (p, 100-p) along the closing axis
    support: str = "ransac"  # ransac | object: where the support height comes from
    # The arm's shoulder sits this far to the camera's right (PR2 right arm: 0.188 m): side
    # grasps are approached from there, horizontally, towards the patch.
    arm_offset_right_m: float = 0.188
    # gripper geometry (PR2): the closed fingertips reach past the tool point along the
    # approach by reach(w) = fingertip_reach_m - fingertip_reach_k w^2
    fingertip_reach_m: float = 0.0193
    fingertip_reach_k: float = 1.87
    finger_clearance_m: float = 0.0015  # the fingertips' lowest point above the support
    pad_half_width_m: float = 0.011  # the pad's half extent across the closing axis
    pad_length_m: float = 0.02  # the pad's extent back from the tool point
    side_min_elevation_m: float = 0.03  # patch centroid above the support for a side grasp
    side_min_height_m: float = 0.05  # only patches this tall are grasped from the side first
    side_tilt_rad: float = 0.26  # side approach tilted down by this much
    side_band_m: float = 0.012  # half height of the band the side pads close on
    top_fraction: float = 0.25  # a patch in this top fraction of the object gets a top grasp
    thin_width_m: float = 0.03  # features this narrow and not taller than below: top pinch
    thin_max_height_m: float = 0.09
    rim_depth_m: float = 0.012  # rim pinches close this far below the rim's top
    rim_max_height_m: float = 0.04  # a ring patch taller than this is a wall, not a rim
    directions: int = 12  # horizontal closing directions scanned for top grasps
    round_band_m: float = 0.006  # patch points this close to the pads' height: round section?
    seed: int = 0


@dataclass(frozen=True)
class _Scene:
    """What the pose needs from the frame besides the patch."""

    camera: FloatArray  # camera position (world)
    object_points: FloatArray  # the target's visible points (or the patch's)
    support_z: float | None  # support height, None when unknown


class DominantPlane:
    def __init__(self, config: DominantPlaneConfig) -> None:
        if config.method not in ("pca", "ransac"):
            raise ConfigError(
                f"dominant_plane: method must be pca or ransac, not {config.method!r}"
            )
        if config.support not in ("ransac", "object"):
            raise ConfigError(
                f"dominant_plane: support must be ransac or object, not {config.support!r}"
            )
        self.config = config
        self.up = np.asarray(config.up, dtype=np.float64)
        self.up /= np.linalg.norm(self.up)

    def __call__(
        self, region: Region, frame: CameraFrame, scene: GraspScene | None = None
    ) -> GripperPose | NoResult:
        return self._pose(region, frame, scene)

    # -- inputs ------------------------------------------------------------------------------
    def _fit(self, points: FloatArray) -> Plane | NoResult:
        if self.config.method == "pca":
            return pca_plane(points)
        found = ransac_plane(
            points, self.config.ransac_threshold_m, np.random.default_rng(self.config.seed)
        )
        if found is None:
            return NoResult(STAGE, "no plane", "RANSAC found no plane in the patch")
        return pca_plane(points[found[1]]) if found[1].sum() >= 3 else found[0]

    def _scene(
        self, frame: CameraFrame, patch: FloatArray, given: GraspScene | None = None
    ) -> _Scene:
        camera = np.asarray(frame.extrinsics, dtype=np.float64)[:3, 3]
        found = given.regions if given is not None else None
        if found is not None and found.object_points is not None:
            obj = finite_points(found.object_points)
            if found.support_z is not None:
                return _Scene(camera, obj, float(found.support_z))
            return _Scene(camera, obj, self._support_z(frame, obj, True))
        obj, masked = patch, False
        seg = np.asarray(frame.segmentation)
        depth = np.asarray(frame.depth)
        window: tuple[slice, slice] | None = None
        if frame.target_id and seg.shape == depth.shape:
            mask = seg == frame.target_id
            pts, pix = finite_cloud(frame, mask)
            if len(pts) >= 20:
                obj, masked = pts[:: max(1, len(pts) // 3000)], True
                (v0, u0), (v1, u1) = pix.min(axis=0), pix.max(axis=0)
                mv, mu = max(v1 - v0, 20), max(u1 - u0, 20)  # the object's box, enlarged
                window = (
                    slice(max(v0 - mv, 0), v1 + mv + 1),
                    slice(max(u0 - mu, 0), u1 + mu + 1),
                )
        support = self._support_z(frame, obj, masked, window) if depth.ndim == 2 else None
        return _Scene(camera, obj, support)

    def _support_z(
        self,
        frame: CameraFrame,
        obj: FloatArray,
        masked: bool,
        window: tuple[slice, slice] | None = None,
    ) -> float | None:
        """The support's height under the object: a RANSAC plane through the cloud within
        25 cm (horizontally) of the object and below its middle, if it is horizontal; else the
        object's lowest visible point when the object is known from the mask."""
        c = self.config
        bottom = float(percentile(obj[:, 2], 1))
        if c.support == "ransac":
            height, width = np.shape(frame.depth)
            rows, cols = window if window is not None else (slice(None), slice(None))
            rows_in, cols_in = range(height)[rows], range(width)[cols]  # the object's box
            step = max(1, int(np.sqrt(len(rows_in) * len(cols_in) / 4000)))
            cloud, _ = grid_cloud(frame, rows_in[::step], cols_in[::step])
            centre = obj.mean(axis=0)
            around = (
                (row_norms(cloud[:, :2] - centre[:2]) < 0.25)
                & (cloud[:, 2] < bottom + 0.02)
                & (cloud[:, 2] > bottom - 0.15)
            )
            near = np.compress(around, cloud, axis=0)
            if len(near) >= 50:
                near = near[:: max(1, len(near) // 1500)]
                found = ransac_plane(
                    near, 0.004, np.random.default_rng(c.seed), 60, self.up, max_tilt_deg=15.0
                )
                if found is not None and found[1].sum() >= 30:
                    inliers = np.compress(found[1], near, axis=0)
                    plane = pca_plane(inliers)
                    if abs(plane.normal @ self.up) > 0.95:
                        return float(median(inliers @ self.up))
        if masked:  # the object rests on the support: its lowest visible point
            return bottom
        return None

    # -- the stage ---------------------------------------------------------------------------
    def _pose(
        self, region: Region, frame: CameraFrame, given: GraspScene | None
    ) -> GripperPose | NoResult:
        c = self.config
        points = finite_points(region.points)
        if len(points) < c.min_points:
            return NoResult(
                STAGE, "patch too small", f"{len(points)} finite points, need {c.min_points}"
            )
        plane = self._fit(points)
        if isinstance(plane, NoResult):
            return plane
        scene = self._scene(frame, points, given)
        centroid = points.mean(axis=0)
        normal = plane.normal.copy()
        if region.normal is not None and np.all(np.isfinite(region.normal)):
            # regionsFromCloud gives the patch's outward normal: keep the plane's on its side
            if normal @ np.asarray(region.normal, dtype=np.float64) < 0:
                normal = -normal
        elif normal @ (scene.camera - centroid) < 0:  # the outward normal faces the camera
            normal = -normal
        if -normal @ self.up > c.max_upward_approach:
            return NoResult(
                STAGE,
                "faces the support",
                f"outward normal {np.round(normal, 2).tolist()} points down at the support",
            )
        narrow = self._extent(points, self._narrow_dir(points))
        if max(narrow, float(np.ptp(points[:, 2]))) < c.min_width_m:
            return NoResult(STAGE, "patch too small", f"extent {narrow * 1000:.1f} mm")
        right = np.asarray(frame.extrinsics, dtype=np.float64)[:3, 0]
        right = right - (right @ self.up) * self.up
        right /= max(float(np.linalg.norm(right)), 1e-9)
        origin = scene.camera + c.arm_offset_right_m * right
        to_obj = centroid[:2] - origin[:2]
        to_obj = np.append(to_obj / max(float(np.linalg.norm(to_obj)), 1e-9), 0.0)
        ring = self._rim(points, centroid, to_obj, scene)
        if ring is not None:
            return ring
        obj = scene.object_points
        obj_top, obj_bottom = float(percentile(obj[:, 2], 99)), float(obj[:, 2].min())
        height = max(obj_top - obj_bottom, 1e-6)
        elevation = np.inf if scene.support_z is None else centroid[2] - scene.support_z
        hz = float(np.ptp(points[:, 2]))
        # a thin feature (a handle, a neck): narrow within its own plane, and not tall
        in_plane = min(self._extent(points, plane.axes[0]), self._extent(points, plane.axes[1]))
        thin = in_plane <= c.thin_width_m and hz <= c.thin_max_height_m
        # faces up: a flat, horizontal patch (the PCA normal of a curved wall seen from above
        # also tilts up, so the patch must be low for its horizontal size too)
        horizontal = float(np.max(np.ptp(points[:, :2], axis=0)))
        faces_up = hz <= 0.01 or (normal @ self.up > 0.6 and hz <= 0.4 * horizontal)
        prefer_top = (
            faces_up
            or hz < c.side_min_height_m
            or elevation < c.side_min_elevation_m
            or thin
            or float(points[:, 2].min()) >= obj_top - c.top_fraction * height
        )
        order = ("top", "side") if prefer_top else ("side", "top")
        reasons = []
        for kind in order:
            if kind == "side" and elevation < c.side_min_elevation_m:
                reasons.append("side grasp would put the fingers into the support")
                continue
            make = self._top if kind == "top" else self._side
            got = make(points, centroid, to_obj, scene)
            if isinstance(got, GripperPose):
                return got
            reasons.append(got)
        return NoResult(STAGE, "patch too wide", "; ".join(reasons))

    # -- helpers -----------------------------------------------------------------------------
    def _extent(self, pts: FloatArray, d: FloatArray) -> float:
        t = pts @ d
        p = self.config.width_percentile
        if not len(t):
            return 0.0
        lo, hi = percentile(t, [p, 100 - p])
        return float(hi - lo)

    def _narrow_dir(self, pts: FloatArray) -> FloatArray:
        """The horizontal direction (of 24) across which the points are narrowest."""
        dirs = _horizontal_dirs(24)
        return dirs[int(np.argmin(np.ptp(pts @ dirs.T, axis=0)))]

    def _reach(self, width: float) -> float:
        c = self.config
        return max(c.fingertip_reach_m - c.fingertip_reach_k * width * width, 0.0)

    def _frame(self, approach: FloatArray, closing: FloatArray) -> FloatArray:
        x = approach / np.linalg.norm(approach)
        y = closing - x * float(closing @ x)
        y /= np.linalg.norm(y)
        return np.column_stack([x, y, np.cross(x, y)])

    def _pose_out(self, position: FloatArray, rot: FloatArray, width: float) -> GripperPose:
        return GripperPose(
            position=np.asarray(position, dtype=np.float64),
            rotation=rot,
            pre_grasp_offset=self.config.pre_grasp_offset_m,
            width=float(width),
        )

    def _rim(
        self, pts: FloatArray, centroid: FloatArray, to_obj: FloatArray, scene: _Scene
    ) -> GripperPose | None:
        """A ring-shaped patch: low, with its centroid in a hole (far from every point) and
        its points all round it (a curved wall seen from one side is not a ring)."""
        c = self.config
        rel = pts[:, :2] - centroid[:2]
        radial = np.linalg.norm(rel, axis=1)
        if not (radial.min() > 0.015 and radial.mean() > 0.02):
            return None
        zmax, zmin = float(percentile(pts[:, 2], 99)), float(pts[:, 2].min())
        sectors = np.unique(((np.arctan2(rel[:, 1], rel[:, 0]) + np.pi) / (np.pi / 6)).astype(int))
        if len(sectors) < 10 or zmax - zmin > c.rim_max_height_m:
            return None
        top = pts[pts[:, 2] >= zmax - 0.01]
        near = top[np.argmin((top[:, :2] - centroid[:2]) @ to_obj[:2])]
        r_dir = np.append(near[:2] - centroid[:2], 0.0)
        r_dir /= np.linalg.norm(r_dir)
        z = max(zmax - c.rim_depth_m, zmin + self._reach(0.01) + 0.002)
        z = min(z, zmax + 0.005)
        if scene.support_z is not None:
            z = max(z, scene.support_z + self._reach(0.01) + c.finger_clearance_m)
        rot = self._frame(-self.up, r_dir)
        return self._pose_out(np.array([near[0], near[1], z]), rot, 0.01)

    def _top(
        self, pts: FloatArray, centroid: FloatArray, to_obj: FloatArray, scene: _Scene
    ) -> GripperPose | str:
        c = self.config
        limit = c.max_opening_m - c.opening_margin_m
        zmax = float(percentile(pts[:, 2], 99))
        z_tool = min(float(centroid[2]), zmax - c.insert_depth_m)
        obj = scene.object_points
        # every direction's chord: the object's points under the pads' width, between the
        # fingertips' lowest reach and the pads' top (the patch itself where that has < 4)
        z_lo = z_tool - self._reach(0.0)
        if scene.support_z is not None:
            z_lo = max(z_lo, scene.support_z + c.finger_clearance_m)
        dirs = _horizontal_dirs(c.directions)
        perps = np.column_stack([-dirs[:, 1], dirs[:, 0], np.zeros(len(dirs))])
        band = (obj[:, 2] >= z_lo) & (obj[:, 2] <= z_tool + c.pad_length_m)
        under = band[:, None] & (np.abs((obj - centroid) @ perps.T) <= c.pad_half_width_m)
        q = np.array([c.width_percentile, 100 - c.width_percentile])
        lo, hi = column_percentiles(obj @ dirs.T, under, q)
        few = under.sum(axis=0) < 4
        if few.any():
            lo[few], hi[few] = column_percentiles(pts @ dirs[few].T, None, q)
        j = int(np.argmin(hi - lo))
        w, d, mid = (
            float(hi[j] - lo[j]),
            dirs[j],
            0.5 * float(lo[j] + hi[j]) - float(centroid @ dirs[j]),
        )
        if w > limit:
            return f"top chord {w * 100:.1f} cm > {limit * 100:.1f} cm"
        if d @ np.array([-to_obj[1], to_obj[0], 0.0]) < 0:  # a consistent sign
            d = -d
            mid = -mid
        centre = np.array([centroid[0], centroid[1], 0.0]) + d * mid
        round_ = _round_section(pts[np.abs(pts[:, 2] - z_tool) <= c.round_band_m], limit)
        if round_ is not None and np.linalg.norm(round_[0] - centroid[:2]) <= round_[1]:
            # a round section seen from one side (a ball's band, a can's wall): the chord
            # through the visible patch's centroid misses the axis; close across the diameter
            centre, w = np.append(round_[0], 0.0), 2.0 * round_[1]
        z = z_tool
        if scene.support_z is not None:
            z = max(z, scene.support_z + self._reach(w) + c.finger_clearance_m)
        pos = np.array([centre[0], centre[1], z])
        return self._pose_out(pos, self._frame(-self.up, d), max(w, c.min_width_m))

    def _side(
        self, pts: FloatArray, centroid: FloatArray, to_obj: FloatArray, scene: _Scene
    ) -> GripperPose | str:
        c = self.config
        limit = c.max_opening_m - c.opening_margin_m
        closing = np.asarray(np.cross(self.up, to_obj), dtype=np.float64)
        # the pads close on the patch at its centroid's height (its silhouette width); the
        # whole object's band only where the patch has too few points there
        band = pts[np.abs(pts[:, 2] - centroid[2]) <= c.side_band_m]
        if len(band) < 10:
            obj = scene.object_points
            band = obj[np.abs(obj[:, 2] - centroid[2]) <= c.side_band_m]
            band = band if len(band) >= 10 else pts
        w = self._extent(band, closing)
        if w > limit:
            return f"side chord {w * 100:.1f} cm > {limit * 100:.1f} cm"
        lo, hi = percentile(band @ closing, [c.width_percentile, 100 - c.width_percentile])
        mid = 0.5 * float(lo + hi)
        front = float(percentile(band @ to_obj, c.width_percentile))
        depth = float(np.ptp(band @ to_obj))
        along = front + min(max(0.5 * w, 0.005), max(depth, 0.5 * w))
        pos = centroid + closing * (mid - centroid @ closing) + to_obj * (along - centroid @ to_obj)
        tilt = c.side_tilt_rad
        approach = to_obj * np.cos(tilt) - self.up * np.sin(tilt)
        return self._pose_out(pos, self._frame(approach, closing), max(w, c.min_width_m))


def _horizontal_dirs(n: int) -> FloatArray:
    """``n`` unit horizontal directions evenly over half a turn, as rows."""
    a = np.linspace(0.0, np.pi, n, endpoint=False)
    return np.column_stack([np.cos(a), np.sin(a), np.zeros(n)])


def _round_section(
    pts: FloatArray, max_diameter: float, min_radius: float = 0.015
) -> tuple[FloatArray, float] | None:
    """Centre (x, y) and radius of a circle through the points' horizontal positions, when
    they lie on one (an arc of at least 90°, residual under 4 % of the radius) of diameter at
    most ``max_diameter``; None otherwise."""
    if len(pts) < 12:
        return None
    xy = pts[:, :2]
    a = np.column_stack([xy, np.ones(len(xy))])
    sol, *_ = np.linalg.lstsq(a, (xy**2).sum(axis=1), rcond=None)
    centre = sol[:2] / 2.0
    r2 = float(sol[2] + centre @ centre)
    if r2 <= 0:
        return None
    radius = float(np.sqrt(r2))
    dist = np.linalg.norm(xy - centre, axis=1)
    if not (min_radius <= radius <= max_diameter / 2):
        return None
    if float(np.sqrt(np.mean((dist - radius) ** 2))) > 0.04 * radius:
        return None
    ang = np.sort(np.arctan2(xy[:, 1] - centre[1], xy[:, 0] - centre[0]))
    gaps = np.diff(np.append(ang, ang[0] + 2 * np.pi))
    if 2 * np.pi - float(gaps.max()) < np.pi / 2:  # the arc the points cover
        return None
    return centre, radius
