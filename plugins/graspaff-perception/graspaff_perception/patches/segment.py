"""Finding the target in the scene cloud: its points, their pixels and the support's height.

With ``use_sim_mask`` the simulator's segmentation mask of the target gives its pixels.
Otherwise, on every ``coarse_stride``-th pixel, the support plane is found by RANSAC (normal
within ``max_support_tilt_deg`` of up), refitted clear of the objects' bottoms and removed with
everything below ``object_lift_m``; the rest is voxel-down-sampled and split into Euclidean
clusters, clusters near in 3-D and touching in the image are joined into objects (parts seen
across a depth step), and the target is the object nearest the camera's optical axis (the head
looks at the target).  Its full-resolution points are those of its image box above
``fine_lift_m`` whose clusters reach its points, with the in-between pixels of the depth steps
at its silhouette (which the simulator's mask gives it).  The support's height under the
target (the canonical frame's origin) comes from that plane, or with the mask from the pixels
around it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import ndimage
from scipy.spatial import cKDTree

from graspaff.types import CameraFrame, FloatArray, NoResult
from graspaff_perception.frames import finite_cloud, grid_cloud
from graspaff_perception.geometry import (
    UP,
    BoolArray,
    IntArray,
    Plane,
    cluster_labels,
    euclidean_clusters,
    pca_plane,
    ransac_plane,
    row_norms,
    voxel_downsample,
    voxel_groups,
)
from graspaff_perception.patches.config import STAGE, SegmentConfig


@dataclass(frozen=True)
class Target:
    """The segmented target: its world points, their pixels (v, u), and the height of the
    support it rests on (the canonical frame's origin)."""

    points: FloatArray
    pixels: npt.NDArray[np.int64]
    support_z: float


def plane_height(plane: Plane, xy: FloatArray) -> float:
    """Height of a (non-vertical) plane at the horizontal position ``xy``."""
    n = plane.normal
    return float((plane.offset - n[0] * xy[0] - n[1] * xy[1]) / n[2])


def horizontal_plane(
    points: FloatArray, threshold: float, iterations: int, config: SegmentConfig, seed: int
) -> tuple[Plane, BoolArray] | None:
    """:func:`ransac_plane` for a support: its normal within ``max_support_tilt_deg`` of up,
    drawn with ``seed``."""
    return ransac_plane(
        points,
        threshold,
        np.random.default_rng(seed),
        iterations=iterations,
        up=UP,
        max_tilt_deg=config.max_support_tilt_deg,
    )


def support_height(
    frame: CameraFrame,
    points: FloatArray,
    pixels: npt.NDArray[np.int64],
    config: SegmentConfig,
    seed: int = 0,
) -> float:
    """The support's height under a masked target: a horizontal RANSAC plane through the
    pixels around the target's image box (not the target's own), within 10 cm below its lowest
    point; the lowest point when there is none.  (A ball's or a bowl's lowest *visible* point
    is well above the table, which would shift every height feature.)"""
    bottom = float(points[:, 2].min())
    (v0, u0), (v1, u1) = pixels.min(axis=0), pixels.max(axis=0)
    mv, mu = max((v1 - v0) // 2, 10), max((u1 - u0) // 2, 10)
    ring = np.zeros(np.shape(frame.depth), bool)
    ring[max(v0 - mv, 0) : v1 + mv + 1 : 2, max(u0 - mu, 0) : u1 + mu + 1 : 2] = True
    ring &= np.asarray(frame.segmentation) != frame.target_id
    cloud, _ = finite_cloud(frame, ring)
    cloud = cloud[(cloud[:, 2] < bottom + 0.01) & (cloud[:, 2] > bottom - 0.1)]
    if len(cloud) < config.min_object_points:
        return bottom
    found = horizontal_plane(
        cloud[:: max(1, len(cloud) // 1500)], config.support_threshold_m / 2, 60, config, seed
    )
    if found is None:
        return bottom
    return min(plane_height(found[0], points[:, :2].mean(axis=0)), bottom)


def segment_target(frame: CameraFrame, config: SegmentConfig, seed: int = 0) -> Target | NoResult:
    """The target's points, pixels and support height, or why there are none (RANSAC drawn
    with ``seed``)."""
    if config.use_sim_mask:
        if frame.target_id == 0:
            return NoResult(STAGE, "no object found", "use_sim_mask is set but target_id is 0")
        pts, pix = finite_cloud(frame, np.asarray(frame.segmentation) == frame.target_id)
        if len(pts) < config.min_object_points:
            return NoResult(STAGE, "no object found", f"{len(pts)} target points in the mask")
        return Target(pts, pix, support_height(frame, pts, pix, config, seed))
    # coarse to fine: plane and clusters on every ``coarse_stride``-th pixel, then the target
    # at full resolution inside the chosen cluster's image box
    step = max(1, config.coarse_stride)
    height, width = np.shape(frame.depth)
    pts, pix = grid_cloud(frame, range(0, height, step), range(0, width, step))
    if len(pts) < config.min_object_points / step**2:
        return NoResult(STAGE, "empty cloud", f"{len(pts)} valid depth points (every {step}th)")
    eye = frame.extrinsics[:3, 3]
    near = row_norms(pts - eye) < config.max_range_m
    pts, pix = np.compress(near, pts, axis=0), np.compress(near, pix, axis=0)
    found = support_plane(pts, config, seed)
    if found is None:
        return NoResult(STAGE, "no support plane", "RANSAC found no horizontal plane")
    plane, roughness = found
    above = plane.distance(pts) > max(config.object_lift_m, 4 * roughness)
    pts, pix = np.compress(above, pts, axis=0), np.compress(above, pix, axis=0)
    if len(pts) < config.min_object_points / step**2:
        return NoResult(STAGE, "no object found", "nothing above the support plane")
    keep = voxel_downsample(pts, config.cluster_voxel_m)
    pts, pix = np.take(pts, keep, axis=0), np.take(pix, keep, axis=0)
    clusters = euclidean_clusters(pts, config.cluster_radius_m, config.min_cluster_points)
    clusters = [c for c in clusters if _diagonal(pts[c]) <= config.max_object_m]  # furniture
    axis = frame.extrinsics[:3, 2]
    best, best_d = None, np.inf
    groups = object_groups(pts, pix, clusters, config.group_gap_m, 1.5 * step, config.max_object_m)
    for c in groups:
        cp = np.take(pts, c, axis=0)
        # the object must touch the support (resting on it)
        if plane.distance(cp).min() > 0.03:
            continue
        rel = cp.mean(axis=0) - eye
        d = float(np.linalg.norm(rel - (rel @ axis) * axis))
        if d < best_d:
            best, best_d = c, d
    if best is None:
        return NoResult(
            STAGE, "no object found", f"{len(clusters)} object-sized clusters, none on the support"
        )
    # the full-resolution points of the object's image box above the support
    target = pts[best]
    (v0, u0), (v1, u1) = pix[best].min(axis=0), pix[best].max(axis=0)
    pad = 2 * step
    box = (
        range(height)[max(0, v0 - pad) : v1 + pad + 1],
        range(width)[max(0, u0 - pad) : u1 + pad + 1],
    )
    pts, pix = grid_cloud(frame, *box)
    above = plane.distance(pts) > max(config.fine_lift_m, 4 * roughness)
    pts, pix = np.compress(above, pts, axis=0), np.compress(above, pix, axis=0)
    # in the pieces (Euclidean clusters of their voxels) that reach the object's points: a
    # chain of pixels between the coarse grid's may reach further than those points
    first, voxel = voxel_groups(pts, config.cluster_voxel_m)
    reach = max(config.cluster_voxel_m * 1.5, config.cluster_radius_m)
    reps = np.take(pts, first, axis=0)
    piece = cluster_labels(reps, reach)
    dist, _ = cKDTree(target).query(reps, distance_upper_bound=reach)
    near = np.isin(piece[voxel], piece[np.isfinite(dist)])
    if near.sum() < config.min_object_points:
        return NoResult(STAGE, "no object found", f"target cluster has {int(near.sum())} points")
    if config.mixed_step_m > 0:
        rows, cols = box
        depth = np.asarray(frame.depth)[rows.start : rows.stop, cols.start : cols.stop]
        origin = np.array([rows.start, cols.start])
        near = join_mixed_pixels(depth, pix - origin, near, config.mixed_step_m)
    pts, pix = np.compress(near, pts, axis=0), np.compress(near, pix, axis=0)
    support = min(plane_height(plane, pts[:, :2].mean(axis=0)), float(pts[:, 2].min()))
    return Target(pts, pix, support)


def support_plane(
    points: FloatArray, config: SegmentConfig, seed: int = 0
) -> tuple[Plane, float] | None:
    """The support plane under the scene's ``points`` and its roughness: a horizontal RANSAC
    plane, refitted (PCA) twice to the points within ``support_refit_m`` of it, and the
    robust spread of those points (1.4826 × their median absolute residual).  The RANSAC
    band's own fit is tilted by the bottoms of the objects on the support."""
    found = horizontal_plane(points, config.support_threshold_m, 300, config, seed)
    if found is None:
        return None
    plane, _ = found
    for _ in range(2):
        band = np.abs(plane.distance(points)) < config.support_refit_m
        if band.sum() < 3:
            break
        fit = pca_plane(np.compress(band, points, axis=0))
        plane = fit if fit.normal @ UP > 0 else fit.flipped()
    residual = np.abs(plane.distance(points))
    return plane, 1.4826 * float(np.median(residual[residual < config.support_refit_m]))


def mixed_pixels(depth: FloatArray, step_m: float) -> BoolArray:
    """The in-between pixels of depth steps: those whose depth is more than ``step_m`` beyond
    the nearest and short of the farthest of their eight neighbours' (invalid depths, zero or
    not finite, are nobody's neighbours)."""
    d = np.where(np.isfinite(depth) & (depth > 0), depth, np.nan)
    pad = np.pad(d, 1, constant_values=np.nan)
    h, w = d.shape
    lo, hi = np.full(d.shape, np.inf), np.full(d.shape, -np.inf)
    for dv in range(3):
        for du in range(3):
            if dv != 1 or du != 1:
                lo = np.fmin(lo, pad[dv : dv + h, du : du + w])
                hi = np.fmax(hi, pad[dv : dv + h, du : du + w])
    with np.errstate(invalid="ignore"):
        return (d - lo > step_m) & (hi - d > step_m)


def join_mixed_pixels(
    depth: FloatArray, pixels: npt.NDArray[np.int64], chosen: BoolArray, step_m: float
) -> BoolArray:
    """``chosen`` (over the points at ``pixels`` of the ``depth`` window) with the chains of
    :func:`mixed_pixels` among those points that touch it.  A rendered depth step carries a
    pixel or two of in-between depth, far from both surfaces in 3-D and so in no cluster; the
    simulator's mask gives them to the nearer object (3 366 of the 3 381 such pixels within
    two pixels of the targets of eval seed 0's 90 views), and so does this."""
    v, u = pixels[:, 0], pixels[:, 1]
    seed = np.zeros(depth.shape, bool)
    seed[v[chosen], u[chosen]] = True
    allowed = np.zeros(depth.shape, bool)
    allowed[v, u] = True
    allowed &= mixed_pixels(depth, step_m)
    grown = ndimage.binary_propagation(seed, structure=np.ones((3, 3), bool), mask=seed | allowed)
    return grown[v, u]


def _diagonal(points: FloatArray) -> float:
    return float(np.linalg.norm(np.ptp(points, axis=0)))


def object_groups(
    points: FloatArray,
    pixels: npt.NDArray[np.int64],
    clusters: list[IntArray],
    gap: float,
    pixel_gap: float,
    max_size: float,
) -> list[IntArray]:
    """The clusters joined into objects: two clusters are one object when some of their points
    are within ``gap`` metres in 3-D and ``pixel_gap`` pixels in the image (parts of one
    object seen across a depth step, or split by a thin part below the lift).  A group whose
    diagonal is over ``max_size`` metres is given cluster by cluster instead."""
    n = len(clusters)
    parent = list(range(n))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    lo = [points[c].min(axis=0) for c in clusters]
    hi = [points[c].max(axis=0) for c in clusters]
    trees = [(cKDTree(points[c]), cKDTree(pixels[c])) for c in clusters]
    for i in range(n):
        for j in range(i + 1, n):
            if np.any(lo[i] - gap > hi[j]) or np.any(lo[j] - gap > hi[i]):
                continue  # boxes apart
            near, _ = trees[i][0].query(points[clusters[j]], distance_upper_bound=gap)
            if not np.isfinite(near).any():
                continue
            touch, _ = trees[i][1].query(pixels[clusters[j]], distance_upper_bound=pixel_gap)
            if np.isfinite(touch).any():
                parent[root(i)] = root(j)
    members: dict[int, list[IntArray]] = {}
    for i in range(n):
        members.setdefault(root(i), []).append(clusters[i])
    groups = []
    for parts in members.values():
        joined = np.concatenate(parts)
        if len(parts) > 1 and _diagonal(points[joined]) > max_size:
            groups.extend(parts)
        else:
            groups.append(joined)
    return groups
