"""``grasp_pose=antipodal``: ranked grasps of the chosen patch from what the camera saw.

The stage builds the object's observed surface from ``regionsFromCloud``'s output: the object's
points (``Regions.object_points``, or the patches' when the stage gave none), each labelled with
the patch it belongs to (0 for points in none), with outward normals from a plane fitted to each
point's nearest neighbours and turned towards the camera.  On that surface
:func:`graspaff.grasping.grasp_candidates` finds the grasps of the chosen patch:

* a rim pinch for a ring-shaped patch;
* a side grasp for a tall patch standing well above the support;
* top grasps for the other patches: for scanned horizontal closing directions, the chord the
  pads would close on (the observed surface within the pads' footprint and height band) must
  fit the gripper, meet faces turned towards the pads at both ends (antipodal: mean
  |normal . closing axis| at least ``antipodal_cos``), and end on the chosen patch (a share of
  at least ``min_contact_fraction`` of its end points); the tool point is centred on the chord
  and kept high enough that the closed fingertips stay above the support; top grasps whose
  descending hand would meet a taller part of the object are dropped.

The camera sees an object's top and front only: the sides it does not see are taken to drop
straight from the footprint's outline to the support (:func:`skirts`), so that a box's or a
handle's hidden faces are there for the pads to close on.  A side grasp's tool point is set
back behind the patch's front surface by half the chord it closes on (a round section as deep
as it is wide).
The gripper's opening, fingertip reach and pad size come from the robot (``GraspScene.gripper``);
grasps are approached from its shoulder.  The answer is a ranked list, narrowest chord first
among the top grasps, which the pipeline works through on a failure.  Nothing here reads
simulator truth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from graspaff.grasping import GraspPoseParams, SurfaceContext, grasp_candidates
from graspaff.registry import ConfigError
from graspaff.types import (
    CameraFrame,
    FloatArray,
    GraspScene,
    GripperPose,
    NoResult,
    Region,
    Regions,
)
from graspaff_perception.geometry import estimate_normals, finite_points, percentile

STAGE = "extractGraspPose"


@dataclass
class AntipodalConfig:
    """``grasp_pose=antipodal`` (module docstring)."""

    min_points: int = 10  # a patch needs this many finite points
    max_surface_points: int = 4000  # the observed surface is thinned to about this many
    normal_neighbours: int = 12  # points in each normal's plane fit
    label_radius_m: float = 0.004  # object points this close to a patch point take its label
    antipodal_cos: float = 0.8
    min_contact_fraction: float = 0.6
    directions: int = 24  # horizontal closing directions scanned for top grasps
    alternates: int = 3  # further ranked candidates after the best
    pre_grasp_offset_m: float = 0.10
    side_band_m: float = 0.012  # half height of the band a side grasp's pads close on
    # unseen sides (see :func:`skirts`): grid cell, spacing of the points, gap to the support;
    # skirt_cell_m = 0 leaves them out
    skirt_cell_m: float = 0.005
    skirt_step_m: float = 0.003
    skirt_clearance_m: float = 0.002
    seed: int = 0


class Antipodal:
    """Ranked antipodal grasps of the chosen patch on the observed surface."""

    simulator_truth: tuple[str, ...] = ()

    def __init__(self, config: AntipodalConfig) -> None:
        if config.normal_neighbours < 3:
            raise ConfigError(
                f"grasp_pose.normal_neighbours: {config.normal_neighbours}; expected at least 3"
            )
        if not 0.0 <= config.antipodal_cos <= 1.0:
            raise ConfigError(
                f"grasp_pose.antipodal_cos: {config.antipodal_cos}; expected a number from 0 to 1"
            )
        if not 0.0 <= config.min_contact_fraction <= 1.0:
            raise ConfigError(
                f"grasp_pose.min_contact_fraction: {config.min_contact_fraction}; "
                "expected a share from 0 to 1"
            )
        if config.directions < 1 or config.min_points < 5 or config.alternates < 0:
            raise ConfigError(
                "grasp_pose: directions must be at least 1, min_points at least 5 and "
                f"alternates at least 0 (got {config.directions}, {config.min_points}, "
                f"{config.alternates})"
            )
        self.config = config
        self._last: tuple[Regions, bytes, SurfaceContext] | None = None

    def _surface(self, scene: GraspScene, camera: FloatArray) -> SurfaceContext:
        """The observed surface of ``scene.regions`` seen from ``camera``, computed once for
        the regions of the last call (the pipeline asks for several regions of one object)."""
        key = camera.tobytes()
        if self._last is not None and self._last[0] is scene.regions and self._last[1] == key:
            return self._last[2]
        surface = observed_surface(scene, camera, self.config)
        self._last = (scene.regions, key, surface)
        return surface

    def __call__(
        self, region: Region, frame: CameraFrame, scene: GraspScene
    ) -> list[GripperPose] | NoResult:
        c = self.config
        patch = finite_points(region.points)
        if len(patch) < c.min_points:
            return NoResult(
                STAGE, "patch too small", f"{len(patch)} finite points, need {c.min_points}"
            )
        camera = np.asarray(frame.extrinsics, dtype=np.float64)[:3, 3]
        surface = self._surface(scene, camera)
        support = scene.regions.support_z
        if support is None:
            support = float(surface.points[:, 2].min())
        params = GraspPoseParams.for_gripper(
            scene.gripper,
            antipodal_cos=c.antipodal_cos,
            min_contact_fraction=c.min_contact_fraction,
            directions=c.directions,
            alternates=c.alternates,
            pre_grasp_offset_m=c.pre_grasp_offset_m,
        )
        origin = np.asarray(scene.gripper.approach_xy, dtype=np.float64)
        found = grasp_candidates(patch, support, origin, params, surface, region.label)
        if isinstance(found, NoResult):
            return NoResult(STAGE, found.reason, found.detail)
        return [set_back(g, patch, c.side_band_m) for g in found]


def observed_surface(
    scene: GraspScene, camera: FloatArray, config: AntipodalConfig
) -> SurfaceContext:
    """The object's observed points with patch labels and camera-facing normals."""
    regions = scene.regions
    patches = [(r.label, finite_points(r.points)) for r in regions.regions.values()]
    labelled = np.concatenate([p for _, p in patches])
    labels = np.concatenate([np.full(len(p), lab, dtype=np.int64) for lab, p in patches])
    points = labelled
    if regions.object_points is not None:
        points = finite_points(regions.object_points)
        d, nearest = cKDTree(labelled).query(points, distance_upper_bound=config.label_radius_m)
        hit = np.isfinite(d)
        labels = np.where(hit, labels[np.minimum(nearest, len(labels) - 1)], 0)
    if len(points) > config.max_surface_points:
        keep = np.random.default_rng(config.seed).choice(
            len(points), config.max_surface_points, replace=False
        )
        points, labels = points[keep], labels[keep]
    normals = estimate_normals(points, config.normal_neighbours, viewpoint=camera)
    support = regions.support_z
    if support is None or config.skirt_cell_m <= 0:
        return SurfaceContext(points, labels, normals)
    skirt, skirt_labels, skirt_normals = skirts(points, labels, float(support), config)
    return SurfaceContext(
        np.concatenate([points, skirt]),
        np.concatenate([labels, skirt_labels]),
        np.concatenate([normals, skirt_normals]),
    )


def skirts(
    points: FloatArray, labels: npt.NDArray[np.int64], support_z: float, config: AntipodalConfig
) -> tuple[FloatArray, npt.NDArray[np.int64], FloatArray]:
    """The sides the camera does not see, assumed to drop straight to the support.

    The object's points are binned on a horizontal grid of ``skirt_cell_m``; every occupied
    cell on the footprint's outline (a 4-neighbour empty) gets a column of points from its
    highest point down to ``skirt_clearance_m`` above the support, labelled as that point and
    with horizontal normals pointing out through the empty neighbours."""
    cell = config.skirt_cell_m
    ij = np.floor(points[:, :2] / cell).astype(np.int64)
    ij -= ij.min(axis=0) - 1
    shape = tuple(ij.max(axis=0) + 2)
    top = np.full(shape, -np.inf)
    np.maximum.at(top, (ij[:, 0], ij[:, 1]), points[:, 2])
    occupied = np.isfinite(top)
    highest = np.full(shape, -1, dtype=np.int64)
    order = np.argsort(points[:, 2])  # later (higher) points overwrite lower ones
    highest[ij[order, 0], ij[order, 1]] = order
    out_x = np.zeros(shape)
    out_y = np.zeros(shape)
    for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        empty = ~np.roll(occupied, (-di, -dj), axis=(0, 1))
        out_x += di * empty
        out_y += dj * empty
    outline = occupied & ((out_x != 0) | (out_y != 0))
    ci, cj = np.nonzero(outline)
    source = highest[ci, cj]
    heights = top[ci, cj] - support_z - config.skirt_clearance_m
    steps = np.maximum((heights / config.skirt_step_m).astype(np.int64), 0)
    rows = np.repeat(np.arange(len(source)), steps)
    level = np.concatenate([np.arange(n) for n in steps]) if len(steps) else np.zeros(0)
    base = points[source[rows]]
    skirt = base.copy()
    skirt[:, 2] = base[:, 2] - (level + 1) * config.skirt_step_m
    out = np.column_stack([out_x[ci, cj], out_y[ci, cj]])
    outward = outline_normals(np.column_stack([ci, cj]), out)
    direction = np.column_stack([outward, np.zeros(len(ci))])[rows]
    return skirt, height_labels(skirt[:, 2], labels[source[rows]], points, labels), direction


def outline_normals(cells: npt.NDArray[np.int64], out: FloatArray, k: int = 7) -> FloatArray:
    """Unit outward normals of a footprint's outline: perpendicular to the line through each
    outline cell's ``k`` nearest outline cells, on the side of its empty neighbours ``out``."""
    xy = cells.astype(np.float64)
    k = min(k, len(xy))
    if k < 3:
        return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-9)
    _, nb = cKDTree(xy).query(xy, k=k)
    local = xy[nb] - xy[nb].mean(axis=1, keepdims=True)
    _, vecs = np.linalg.eigh(np.einsum("nki,nkj->nij", local, local))
    normals = vecs[:, :, 0]
    flip = np.einsum("ni,ni->n", normals, out) < 0
    normals[flip] *= -1.0
    return np.asarray(normals, dtype=np.float64)


def height_labels(
    z: FloatArray,
    source: npt.NDArray[np.int64],
    points: FloatArray,
    labels: npt.NDArray[np.int64],
    tolerance_m: float = 0.002,
) -> npt.NDArray[np.int64]:
    """Labels for unseen points at heights ``z`` below observed points labelled ``source``: the
    source's label where its observed points span that height; else the region whose observed
    heights do (the nearest band's centre when several), else the source's."""
    out = source.copy()
    bands = {
        int(r): np.percentile(points[labels == r, 2], [5.0, 95.0])
        for r in np.unique(labels)
        if r > 0 and np.count_nonzero(labels == r) >= 5
    }
    if not bands:
        return out
    names = np.array(list(bands))
    lo = np.array([b[0] for b in bands.values()]) - tolerance_m
    hi = np.array([b[1] for b in bands.values()]) + tolerance_m
    inside = (z[:, None] >= lo) & (z[:, None] <= hi)  # (n, regions)
    own = inside[np.arange(len(z)), np.searchsorted(names, source).clip(0, len(names) - 1)]
    own &= names[np.searchsorted(names, source).clip(0, len(names) - 1)] == source
    gap = np.where(inside, np.abs(z[:, None] - 0.5 * (lo + hi)), np.inf)
    other = inside.any(axis=1) & ~own
    out[other] = names[np.argmin(gap[other], axis=1)]
    return out


def set_back(pose: GripperPose, patch: FloatArray, band_m: float) -> GripperPose:
    """A side grasp's tool point moved behind the patch's front surface by half its width
    across the closing axis (top grasps and rim pinches unchanged)."""
    approach = pose.approach
    if abs(float(approach[2])) >= 0.7:  # a top grasp
        return pose
    horizontal = np.array([approach[0], approach[1], 0.0])
    horizontal /= max(float(np.linalg.norm(horizontal)), 1e-9)
    band = patch[np.abs(patch[:, 2] - pose.position[2]) <= band_m]
    band = band if len(band) >= 10 else patch
    front = float(percentile(band @ horizontal, 2.0))
    along = front + 0.5 * max(pose.width, 0.01)
    position = pose.position + horizontal * (along - float(pose.position @ horizontal))
    return GripperPose(position, pose.rotation, pose.pre_grasp_offset, pose.width, pose.region)
