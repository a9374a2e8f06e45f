"""``regions=patches``: the target object's grasp patches from the scene point cloud.

Following the paper (Sec. IV-B), on the head camera's cloud:

1. **Segment the target.**  With ``use_sim_mask`` the simulator's segmentation mask of the
   target gives its pixels.  Otherwise, on every ``coarse_stride``-th pixel, the support plane
   is found by RANSAC (normal within ``max_support_tilt_deg`` of up), refitted clear of the
   objects' bottoms and removed with everything below ``object_lift_m``; the rest is
   voxel-down-sampled and split into Euclidean clusters, clusters near in 3-D and touching in
   the image are joined into objects (parts seen across a depth step), and the target is the
   object nearest the camera's optical axis (the head looks at the target).  Its
   full-resolution points are those of its image box above ``fine_lift_m`` whose clusters
   reach its points, with the in-between pixels of the depth steps at its silhouette (which
   the simulator's mask gives it).  The support's height under the target (the canonical
   frame's origin) comes from that plane, or with the mask from the pixels around it.
2. **Decompose into patches** (Katz & Tal 2003 style, on the point graph): a k-nearest-
   neighbour graph whose edge length mixes geodesic and angular distance
   ``δ·|p-q|/mean + (1-δ)·(1-n_p·n_q)/mean``; k-means gives ``k`` seeds, every point joins the
   seed nearest along the graph (multi-source Dijkstra), and each patch larger than
   ``max_patch_m`` is split again the same way (binary, hierarchically) down to ``max_depth``.
   This is done for ``draws`` differently down-sampled subsets of the points, and every
   model below averages its probabilities over them.
3. **Label patches** with a grasp region 1-3 by an RBF SVM on per-patch shape-context features
   (position in the object's canonical frame, normal, spread, local cross-section, object
   extents, without the bumps that stand out of a box-like object's ends), trained on the
   catalogue models' ground-truth face labels rendered in SAPIEN
   (:mod:`graspaff_perception.train_regions`).
4. **Refine** (``refine=true``): every full-resolution point gets its own label from its shape
   context and its nearest down-sampled point's patch's SVM scores
   (:mod:`graspaff_perception.refine`), so boundaries may cut patches; small disconnected
   pieces of a region that the refiner was unsure of join the region around them, and so do
   islands: small pieces that another region rings in the image at their own depth.
   With ``context=true`` (default) gradient-boosted trees re-label the points the refiner was
   unsure of from their refiner inputs and the refiner's probabilities around them in the
   image and in 3-D (auto-context), before those clean-ups.  Last (``snap_planes``), the
   points near each boundary take the side of the plane that best separates its two
   regions, where a plane fits it.
5. Points with one label form that :class:`Region`; its dominant plane's normal (outward,
   towards the camera side) and centroid come along for ``extractGraspPose``.
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import numpy.typing as npt
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import ConvexHull, QhullError, cKDTree

from graspaff.registry import ConfigError
from graspaff.types import CameraFrame, FloatArray, NoResult, Region, Regions
from graspaff_perception.frames import check_frame, finite_cloud, grid_cloud
from graspaff_perception.geometry import (
    BoolArray,
    IntArray,
    Plane,
    cluster_labels,
    estimate_normals,
    euclidean_clusters,
    orient_edge_on_normals,
    pca_plane,
    percentile,
    ransac_plane,
    row_norms,
    separating_plane,
    voxel_downsample,
    voxel_groups,
)
from graspaff_perception.manifest import ModelFileError, check_model_file
from graspaff_perception.refine import (
    PointEnsemble,
    PointTrees,
    context_features,
    n_context_features,
    unsure_points,
)
from graspaff_perception.svm import RbfSvm

STAGE = "regionsFromCloud"
M = TypeVar("M", PointEnsemble, PointTrees)
UP = np.array([0.0, 0.0, 1.0])
MODEL_DIR = Path(__file__).resolve().parent / "models"
DEFAULT_SVM = MODEL_DIR / "regions_svm.npz"
DEFAULT_REFINER = MODEL_DIR / "regions_refine.npz"
DEFAULT_CONTEXT = MODEL_DIR / "regions_context.npz"
SET_FILES = ("regions_svm.npz", "regions_refine.npz", "regions_context.npz")  # one set


@dataclass
class PatchesConfig:
    use_sim_mask: bool = False  # take the target's pixels from the simulator's segmentation
    # mask (an oracle setting: a real camera has none); else find the target in the cloud
    model: str = ""  # SVM file (.npz); empty: the shipped models/regions_svm.npz
    refine: bool = True  # point-wise labels from the refiner (else every point takes its patch's)
    refiner: str = ""  # refiner file (.npz); empty: the shipped models/regions_refine.npz
    context: bool = True  # re-label the points the refiner was unsure of from their
    # neighbours' probabilities
    context_model: str = ""  # its file (.npz); empty: the shipped models/regions_context.npz
    more_sets: list[str] = field(default_factory=lambda: ["regions_seed1000"])  # folders of
    # further model sets, each the three files above as `task=train_perception
    # task.output=DIR` writes them (a bare name: a folder of the package's models/); the draws
    # are dealt to the sets in turn, the files above first ([]: those files alone)
    context_below: float = 0.999  # "unsure": the refiner's largest probability is under this
    # segmentation without the mask
    support_threshold_m: float = 0.006  # RANSAC inlier band of the support plane
    support_refit_m: float = 0.0015  # the plane refitted to the points this near it (the
    # band's object bottoms tilt a fit to the whole band)
    max_support_tilt_deg: float = 20.0
    object_lift_m: float = 0.002  # clusters: the points this far above the support
    cluster_radius_m: float = 0.016
    cluster_voxel_m: float = 0.004
    min_cluster_points: int = 30  # smaller clusters (voxel points) are specks, not objects
    group_gap_m: float = 0.04  # clusters this near in 3-D and touching in the image are one
    # object's parts seen across a depth step (an arm in front of a body, a brush's bristles)
    coarse_stride: int = 2  # plane and clusters on every n-th pixel (row and column)
    fine_lift_m: float = 0.0001  # full-resolution target points: this far above the support
    # (both lifts are raised to four times the support's measured roughness where it is more)
    mixed_step_m: float = 0.01  # pixels of in-between depth (this far from their nearest and
    # farthest neighbours') touching the object join it, as the mask gives them (0: off)
    max_object_m: float = 0.45
    max_range_m: float = 2.5
    # decomposition
    max_points: int = 1500
    draws: int = 2  # the labellers' probabilities are averaged over this many down-samplings
    # of the points (seeds seed, seed + 1, ...), each decomposed and scored on its own, draw k
    # by model set k mod the number of sets (so at least one draw a set)
    knn: int = 8
    n_seeds: int = 4
    max_patch_m: float = 0.015
    max_depth: int = 6
    delta: float = 0.7  # weight of geodesic vs angular distance (Katz & Tal's δ)
    trim_end_bumps: bool = True  # the object's extents along u leave out points standing out
    # of a straight end (a bumpy texture's bumps; :func:`end_bumps`), and its frame is
    # refitted without them
    end_bump_min_m: float = 0.0025  # ... when the farthest stands this far out of the end
    edge_on_outward: bool = True  # a near-horizontal normal seen edge-on points away from the
    # object's vertical axis (the viewpoint cannot orient it), not towards the camera
    min_object_points: int = 40
    min_patch_points: int = 6
    min_region_points: int = 3  # a region is reported from this many points (its plane needs
    # 3; the d_h metric scores a region it finds against however few true points there are)
    smooth_k: int = 0  # k-NN majority vote on the labels at full resolution (0: off; the
    # refiner's labels need none, a vote erases thin regions)
    clean_components: bool = True  # a region keeps its largest connected piece; strays join
    # the neighbouring region
    component_radius_m: float = 0.006  # neighbourhood radius of those pieces
    component_min_share: float = 0.5  # pieces under this share of the largest are strays,
    component_max_stray: float = 0.05  # if also under this share of all the object's points
    component_max_confidence: float = 0.7  # and the models' mean probability is at most this
    # (0.8 was chosen for one model set; with two, 0.7 scores lower d_h: docs/perception.md)
    component_min_main: int = 12  # a region whose largest piece is smaller keeps all its pieces
    # (a thin band seen edge-on is specks, none of them its main piece)
    region_min_share: float = 0.03  # a whole region under this share of the points is a stray
    region_min_confidence: float = 0.6  # if the refiner's mean probability is under this
    fill_islands: bool = True  # a small piece that other regions ring in the image at its own
    # depth (no background, no depth step around it) takes their label, however sure
    island_ring_px: int = 2  # width of the ring of pixels looked at around a piece
    island_far_m: float = 0.03  # a blob (a 2 x 2 pixel block or more) this far from its
    # region's largest piece is an island even at the silhouette (inf: never)
    snap_planes: bool = True  # where a plane separates two regions' points near their
    # boundary but for a few, those few take the plane's side (a curved boundary: left alone)
    snap_radius_m: float = 0.004  # two regions meet where their points are this close
    snap_band_m: float = 0.015  # the plane is fitted to the two regions' points this near
    # where they meet
    snap_min_agree: float = 0.95  # the share of those points the plane must put on their side
    snap_margin_m: float = 0.0005  # points nearer the plane than this keep their label (a
    # part's face in the cut's plane: a step where a taller part meets a lower one)
    seed: int = 0


@dataclass(frozen=True)
class Decomposition:
    """The object's (down-sampled) points, their normals and their patch index."""

    points: FloatArray
    normals: FloatArray
    patch: npt.NDArray[np.int64]
    frame: FloatArray  # (4, 4) canonical object frame: columns u, v, up, origin
    extent: BoolArray | None = None  # the points that set the object's extents (None: all)

    @cached_property
    def context(self) -> ShapeContext:
        """The points seen in the canonical frame (computed once, for patch and point
        features alike)."""
        return shape_context(self)


@dataclass(frozen=True)
class Target:
    """The segmented target: its world points, their pixels (v, u), and the height of the
    support it rests on (the canonical frame's origin)."""

    points: FloatArray
    pixels: npt.NDArray[np.int64]
    support_z: float


# -- segmentation ---------------------------------------------------------------------------


def plane_height(plane: Plane, xy: FloatArray) -> float:
    """Height of a (non-vertical) plane at the horizontal position ``xy``."""
    n = plane.normal
    return float((plane.offset - n[0] * xy[0] - n[1] * xy[1]) / n[2])


def horizontal_plane(
    points: FloatArray, threshold: float, iterations: int, config: PatchesConfig
) -> tuple[Plane, BoolArray] | None:
    """:func:`ransac_plane` for a support: its normal within ``max_support_tilt_deg`` of up,
    drawn with the config's seed."""
    return ransac_plane(
        points,
        threshold,
        np.random.default_rng(config.seed),
        iterations=iterations,
        up=UP,
        max_tilt_deg=config.max_support_tilt_deg,
    )


def support_height(
    frame: CameraFrame, points: FloatArray, pixels: npt.NDArray[np.int64], config: PatchesConfig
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
        cloud[:: max(1, len(cloud) // 1500)], config.support_threshold_m / 2, 60, config
    )
    if found is None:
        return bottom
    return min(plane_height(found[0], points[:, :2].mean(axis=0)), bottom)


def segment_target(frame: CameraFrame, config: PatchesConfig) -> Target | NoResult:
    """The target's points, pixels and support height, or why there are none."""
    if config.use_sim_mask:
        if frame.target_id == 0:
            return NoResult(STAGE, "no object found", "use_sim_mask is set but target_id is 0")
        pts, pix = finite_cloud(frame, np.asarray(frame.segmentation) == frame.target_id)
        if len(pts) < config.min_object_points:
            return NoResult(STAGE, "no object found", f"{len(pts)} target points in the mask")
        return Target(pts, pix, support_height(frame, pts, pix, config))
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
    found = support_plane(pts, config)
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


def support_plane(points: FloatArray, config: PatchesConfig) -> tuple[Plane, float] | None:
    """The support plane under the scene's ``points`` and its roughness: a horizontal RANSAC
    plane, refitted (PCA) twice to the points within ``support_refit_m`` of it, and the
    robust spread of those points (1.4826 × their median absolute residual).  The RANSAC
    band's own fit is tilted by the bottoms of the objects on the support."""
    found = horizontal_plane(points, config.support_threshold_m, 300, config)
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


# -- decomposition --------------------------------------------------------------------------


def footprint_axes(xy: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The minimum-area rectangle around horizontal points (rotating calipers over their convex
    hull's edges): its long axis (a unit 2-vector) and its centre.  A box's footprint gives its
    sides' directions even when the view shows it unevenly, where the principal axis of the
    points tilts towards the side that shows the most; points in a line or fewer than three
    fall back to that principal axis."""
    try:
        hull = xy[ConvexHull(xy).vertices]
    except (QhullError, ValueError):
        c = xy.mean(axis=0) if len(xy) else np.zeros(2)
        cov = np.cov((xy - c).T) if len(xy) > 2 else np.eye(2)
        return np.linalg.eigh(cov)[1][:, 1], c
    edge = np.roll(hull, -1, axis=0) - hull
    angle = np.unique(np.arctan2(edge[:, 1], edge[:, 0]) % (np.pi / 2))
    axes = np.stack([np.cos(angle), np.sin(angle)], axis=1)  # (A, 2); the other side: normal
    along = hull @ axes.T  # (H, A)
    across = hull @ np.stack([-axes[:, 1], axes[:, 0]], axis=1).T
    ext_a, ext_c = np.ptp(along, axis=0), np.ptp(across, axis=0)
    k = int(np.argmin(ext_a * ext_c))
    a = axes[k]
    b = np.array([-a[1], a[0]])
    mid = 0.5 * (along[:, k].max() + along[:, k].min()) * a
    mid = mid + 0.5 * (across[:, k].max() + across[:, k].min()) * b
    return (a if ext_a[k] >= ext_c[k] else b), mid


def taller_end(t: FloatArray, h: FloatArray, band: float = 0.2, margin: float = 0.05) -> int:
    """+1 if the points' far end along ``t`` is the taller, -1 if the near end is: the top
    heights (98th percentile) of the two end bands (``band`` of the extent each), when they
    differ by more than ``margin`` of the object's height; else the sign of the correlation
    of height with position (for objects whose ends are equally tall).  The end tops do not
    depend on how much of the sides a view shows, which sways the correlation."""
    if len(t) < 3 or np.ptp(t) <= 0 or np.ptp(h) <= 0:
        return 1
    near, far = t <= t.min() + band * np.ptp(t), t >= t.max() - band * np.ptp(t)
    top_near, top_far = percentile(h[near], 98), percentile(h[far], 98)
    if abs(top_far - top_near) > margin * float(h.max()):
        return 1 if top_far > top_near else -1
    return -1 if np.corrcoef(t, h)[0, 1] < 0 else 1


def canonical_frame(points: FloatArray, support_z: float) -> FloatArray:
    """Object frame: origin at the support height under the centre of the points' footprint
    rectangle (:func:`footprint_axes`), up = z, u its long side turned towards the taller end
    (:func:`taller_end`), v = up × u."""
    xy = points[:, :2]
    u2, c = footprint_axes(xy)
    h = points[:, 2] - support_z
    u2 = u2 * taller_end((xy - c) @ u2, h)
    u = np.array([u2[0], u2[1], 0.0])
    v = np.cross(UP, u)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2] = u, v, UP
    m[:3, 3] = [c[0], c[1], support_z]
    return m


def _local(points: FloatArray, frame: FloatArray) -> FloatArray:
    """Points in a canonical frame: (u, v, h)."""
    return (points - frame[:3, 3]) @ frame[:3, :3]


END_SLAB_M = 0.010  # an end: the points this near the object's extreme along u
END_BIN_M = 0.005  # across it, bins this wide; each bin's outermost point
END_TOLERANCE_M = 0.001  # a straight end: a line across v through all but a few bins'
END_STRAIGHT_SHARE = 0.6  # outermost points (this share of the bins, within the tolerance)
END_MIN_BINS = 4  # and at least this many bins (a thin object's end is not tested)
END_MAX_SLOPE = 0.1  # the line within about 6 degrees of square to u
END_MARGIN_M = 0.0005  # a point farther than this beyond the line stands out of the end
END_MIN_FILL = 0.9  # only a box-like footprint's ends: the points' convex hull fills this
# share of their minimum-area rectangle (boxes, books, sponges 0.94-1.0; round or tapering
# objects under 0.89: a ball's far side can look straight)


def _beyond_straight_edge(u: FloatArray, v: FloatArray, min_out: float) -> BoolArray:
    """The points standing out beyond the far end (largest ``u``) when that end is a
    straight edge across ``v`` and the farthest of them stands ``min_out`` or more out."""
    out = np.zeros(len(u), bool)
    near = np.flatnonzero(u > u.max() - END_SLAB_M)
    if len(near) < 2 * END_MIN_BINS:
        return out
    bins = np.floor((v[near] - v[near].min()) / END_BIN_M).astype(np.int64)
    edge = np.full(int(bins.max()) + 1, -np.inf)
    np.maximum.at(edge, bins, u[near])
    centre = (np.arange(len(edge)) + 0.5) * END_BIN_M + v[near].min()
    filled = np.isfinite(edge)
    edge, centre = edge[filled], centre[filled]
    if len(edge) < END_MIN_BINS:
        return out
    on = np.abs(edge - np.median(edge)) <= 1.5 * END_TOLERANCE_M
    line = np.zeros(2)
    for _ in range(3):  # a line through the bins' outermost points, refitted to its inliers
        if on.sum() < 2:
            return out
        line = np.polyfit(centre[on], edge[on], 1)
        on = np.abs(edge - np.polyval(line, centre)) <= END_TOLERANCE_M
    if on.mean() < END_STRAIGHT_SHARE or abs(line[0]) > END_MAX_SLOPE:
        return out
    standing = u[near] - np.polyval(line, v[near])
    if standing.max() < min_out:
        return out
    out[near[standing > END_MARGIN_M]] = True
    return out


def end_bumps(local: FloatArray, min_out: float) -> BoolArray:
    """The points (in the canonical frame) that stand out of the object's straight ends along
    u: a bumpy texture's half-spheres on an end face, or over its edge from the top.

    The models place a boundary that has no geometric cue (a sponge's layers) from the
    object's extents, and a bump 3.5 mm out of an end moves them.  At each end, each 5 mm
    bin across v gives its outermost point; where a line through all but a few of those
    (:data:`END_STRAIGHT_SHARE`) shows a straight end, and the farthest point stands
    ``min_out`` or more beyond it, the points over :data:`END_MARGIN_M` beyond it are bumps.
    Only a box-like footprint's ends are looked at (:data:`END_MIN_FILL`); a round end (a
    cup's rim), a thin object's end (too few bins) and a straight end with nothing on it are
    left whole."""
    if footprint_fill(local[:, :2]) < END_MIN_FILL:
        return np.zeros(len(local), bool)
    u, v = local[:, 0], local[:, 1]
    return _beyond_straight_edge(u, v, min_out) | _beyond_straight_edge(-u, v, min_out)


def footprint_fill(uv: FloatArray) -> float:
    """The share of the footprint's axis-aligned rectangle (in the canonical frame: the
    minimum-area one) that the points' convex hull fills: about 1 for a box, pi/4 for a
    disc; 0 for points in a line or fewer than three."""
    try:
        area = float(ConvexHull(uv).volume)
    except (QhullError, ValueError):
        return 0.0
    box = float(np.prod(np.ptp(uv, axis=0)))
    return area / box if box > 0 else 0.0


def _sq_dist(a: FloatArray, b: FloatArray) -> FloatArray:
    """Squared distances between the points (last axis) of two broadcastable arrays, summed
    coordinate by coordinate (numpy reduces a short last axis slowly; the sums are the same)."""
    out = (a[..., 0] - b[..., 0]) ** 2
    for j in range(1, a.shape[-1]):
        out += (a[..., j] - b[..., j]) ** 2
    return out


def _first_in_group(group: IntArray, n_groups: int, key: FloatArray) -> IntArray:
    """Per group, the index of the point with the smallest ``key``, the lowest index among
    equal keys (every group non-empty)."""
    low = np.full(n_groups, np.inf)
    np.minimum.at(low, group, key)
    at_low = np.flatnonzero(key == low[group])
    _, first = np.unique(group[at_low], return_index=True)
    return at_low[first]


def _centre_distances(x: FloatArray, centres: FloatArray, group: IntArray) -> FloatArray:
    """Squared distances ``(k, N)`` from every point of ``x`` to each of the ``k`` centres of
    its group (``centres``: ``(n_groups, k, dims)``), summed coordinate by coordinate: the
    sums of ``((x[:, None] - centres[group]) ** 2).sum(-1)``, laid out so that numpy runs
    along the points, not along a short axis."""
    out = np.zeros((centres.shape[1], len(x)))
    for j in range(x.shape[1]):
        out += (x[:, j] - np.take(centres[:, :, j].T, group, axis=1)) ** 2
    return out


def _first_min(d: FloatArray) -> IntArray:
    """``np.argmin(d, axis=0)``, row by row (the first of equal minima)."""
    best, arg = d[0].copy(), np.zeros(d.shape[1], np.int64)
    for j in range(1, len(d)):
        closer = d[j] < best
        best[closer], arg[closer] = d[j, closer], j
    return arg


def _kmeans(
    x: FloatArray,
    group: IntArray,
    n_groups: int,
    k: int,
    rng: np.random.Generator,
    iters: int = 8,
) -> FloatArray:
    """Lloyd's k-means with k-means++ seeding, run in every group of points at once; returns
    the centres, ``(n_groups, k, dims)``.  The first centre is a uniformly drawn point of the
    group, each next one a point drawn with probability proportional to its squared distance
    to the nearest centre so far (the smallest ``Exp(1) / d²``).  A centre that loses all its
    points stays where it was."""
    n, dims = len(x), x.shape[1]
    pick = _first_in_group(group, n_groups, rng.random(n))
    centres = [x[pick]]
    d2 = _sq_dist(x, np.take(x[pick], group, axis=0))
    for _ in range(1, k):
        race = np.where(d2 > 0, rng.exponential(size=n) / np.where(d2 > 0, d2, 1.0), np.inf)
        pick = _first_in_group(group, n_groups, race)
        centres.append(x[pick])
        d2 = np.minimum(d2, _sq_dist(x, np.take(x[pick], group, axis=0)))
    c = np.stack(centres, 1)
    flat = c.reshape(n_groups * k, dims)
    last = None
    for _ in range(iters):
        lab = _first_min(_centre_distances(x, c, group))
        if last is not None and np.array_equal(lab, last):
            break  # converged: the centres would not move again
        last = lab
        cell = group * k + lab
        count = np.bincount(cell, minlength=n_groups * k)
        sums = np.stack([np.bincount(cell, x[:, j], n_groups * k) for j in range(dims)], 1)
        held = count > 0
        flat[held] = sums[held] / count[held, None]
    return c


def _graph(
    points: FloatArray,
    normals: FloatArray,
    k: int,
    delta: float,
    neighbours: tuple[FloatArray, IntArray] | None = None,
) -> csr_matrix:
    """The point graph: each point joined to its ``k`` nearest, weighted by Katz & Tal's mix
    of geodesic and angular distance.  ``neighbours``: the distances and indices of each
    point's nearest points (itself first), at least ``k + 1`` of them, when known already."""
    n = len(points)
    k = min(k + 1, n)
    if neighbours is None:
        dist, nbr = cKDTree(points).query(points, k=k)
    else:
        dist, nbr = neighbours[0][:, :k], neighbours[1][:, :k]
    rows = np.repeat(np.arange(n), k - 1)
    cols = nbr[:, 1:].ravel()
    geo = dist[:, 1:].ravel()
    ang = 1.0 - np.abs(
        np.einsum("ij,ij->i", np.take(normals, rows, axis=0), np.take(normals, cols, axis=0))
    )
    geo_m = geo.mean() if geo.mean() > 0 else 1.0
    ang_m = ang.mean() if ang.mean() > 0 else 1.0
    w = delta * geo / geo_m + (1 - delta) * ang / ang_m + 1e-9
    g = csr_matrix((w, (rows, cols)), shape=(n, n))
    return g.maximum(g.T).tocsr()


def _split(
    patch: IntArray,
    grow: BoolArray,
    k: int,
    points: FloatArray,
    graph: csr_matrix,
    rng: np.random.Generator,
) -> tuple[IntArray, BoolArray]:
    """Split every patch ``p`` with ``grow[p]`` into up to ``k`` patches at once: k-means
    seeds in the patch, then every point joins the seed nearest along the graph's edges inside
    its patch (one multi-source Dijkstra for all of them; a point no seed reaches joins the
    nearest in space).  A patch whose seeds coincide stays whole.  Returns the new patch of
    every point and which patches are new."""
    member = np.flatnonzero(grow[patch])
    group = np.unique(patch[member], return_inverse=True)[1]
    n_groups = int(group.max()) + 1 if len(group) else 0
    x = np.take(points, member, axis=0)
    centres = _kmeans(x, group, n_groups, k, rng)
    near = _centre_distances(x, centres, group)
    seeds = np.stack([_first_in_group(group, n_groups, near[j]) for j in range(k)], 1)
    ordered = np.sort(seeds, axis=1)
    splits = (np.diff(ordered, axis=1) != 0).any(axis=1)
    if not splits.any():
        return patch, np.zeros(int(patch.max()) + 1, bool)
    moved = splits[group]
    rows = np.repeat(np.arange(len(points)), np.diff(graph.indptr))
    inside = patch[rows] == patch[graph.indices]
    indptr = np.concatenate([[0], np.cumsum(np.bincount(rows[inside], minlength=len(points)))])
    sub = csr_matrix((graph.data[inside], graph.indices[inside], indptr), shape=graph.shape)
    sources = np.unique(member[seeds[splits]])
    _, _, owner = dijkstra(
        sub, directed=False, indices=sources, min_only=True, return_predecessors=True
    )
    owner = owner[member].astype(np.int64)
    lost = moved & (owner < 0)
    if lost.any():  # graph components without a seed: nearest seed of the patch in space
        cand = member[seeds[group[lost]]]
        d = _sq_dist(x[lost][:, None], points[cand])
        owner[lost] = cand[np.arange(len(cand)), np.argmin(d, axis=1)]
    label = patch.copy()
    label[member[moved]] = len(points) + owner[moved]
    ids, patch_new = np.unique(label, return_inverse=True)
    return patch_new.astype(np.int64), ids >= len(points)


def _patch_boxes(
    patch: IntArray, n_patches: int, values: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Per patch, the lower and the upper corner of its points' box."""
    lo = np.full((n_patches, values.shape[1]), np.inf)
    hi = np.full((n_patches, values.shape[1]), -np.inf)
    count = np.bincount(patch, minlength=n_patches)
    held = count > 0
    start = (np.cumsum(count) - count)[held]
    ordered = values[np.argsort(patch, kind="stable")]
    lo[held] = np.minimum.reduceat(ordered, start, axis=0)
    hi[held] = np.maximum.reduceat(ordered, start, axis=0)
    return lo, hi


#: Neighbours (the point included) whose PCA gives a point's normal.
NORMAL_NEIGHBOURS = 12


def decompose(
    points: FloatArray, eye: FloatArray, config: PatchesConfig, support_z: float | None = None
) -> Decomposition:
    """Hierarchical patch decomposition of an object's points (already down-sampled): the
    object is split into ``n_seeds`` patches, then, level by level, every new patch wider than
    ``max_patch_m`` with at least ``2 * min_patch_points`` points is split in two, until
    ``max_depth`` levels."""
    rng = np.random.default_rng(config.seed)
    n = len(points)
    near = min(max(NORMAL_NEIGHBOURS, config.knn + 1), n)  # one query for normals and graph
    dist, nbr = (a.reshape(n, near) for a in cKDTree(points).query(points, k=near))
    normals = estimate_normals(points, NORMAL_NEIGHBOURS, eye, nbr)
    if config.edge_on_outward:
        normals = orient_edge_on_normals(points, normals, eye)
    graph = _graph(points, normals, config.knn, config.delta, (dist, nbr))
    z0 = float(points[:, 2].min()) if support_z is None else support_z
    frame = canonical_frame(points, z0)
    extent = None
    if config.trim_end_bumps:
        bumps = end_bumps(_local(points, frame), config.end_bump_min_m)
        if bumps.any():  # refit the frame without them; its ends are then found again
            frame = canonical_frame(points[~bumps], z0)
            extent = ~end_bumps(_local(points, frame), config.end_bump_min_m)
    patch = np.zeros(len(points), np.int64)
    grow = np.array([len(points) > config.n_seeds])
    k = config.n_seeds
    for _ in range(config.max_depth):
        if not grow.any():
            break
        patch, new = _split(patch, grow, k, points, graph, rng)
        lo, hi = _patch_boxes(patch, len(new), points)
        count = np.bincount(patch, minlength=len(new))
        grow = (
            new
            & (np.linalg.norm(hi - lo, axis=1) > config.max_patch_m)
            & (count >= 2 * config.min_patch_points)
        )
        k = 2
    return Decomposition(points, normals, patch, frame, extent)


# -- features -------------------------------------------------------------------------------

N_FEATURES = 24


@dataclass(frozen=True)
class ShapeContext:
    """A decomposition seen in its canonical frame: what patch and point features share."""

    local: FloatArray  # (N, 3) points as (u, v, h)
    normals: FloatArray  # (N, 3) normals in the same frame
    lo: FloatArray  # (3,) lower corner of the points' box
    ext: FloatArray  # (3,) its extents (at least 1 mm)
    half_u: float  # largest |u|, |v|
    half_v: float
    height: float  # largest h
    radial: FloatArray  # (N,) distance from the vertical axis
    rmax: float
    bins: npt.NDArray[np.int64]  # (N,) tenth along u of every point
    prof_h: FloatArray  # (10,) highest h per tenth (0 for an empty one)
    prof_w: FloatArray  # (10,) extent along v per tenth


def shape_context(dec: Decomposition) -> ShapeContext:
    local = _local(dec.points, dec.frame)
    kept = local if dec.extent is None else local[dec.extent]  # bumps lie near an end only
    lo, hi = kept.min(axis=0), kept.max(axis=0)
    ext = np.maximum(hi - lo, 1e-3)
    radial = row_norms(local[:, :2])
    bins = np.clip(((local[:, 0] - lo[0]) / ext[0] * 10).astype(np.int64), 0, 9)
    h_hi, v_lo, v_hi = np.full(10, -np.inf), np.full(10, np.inf), np.full(10, -np.inf)
    np.maximum.at(h_hi, bins, local[:, 2])
    np.minimum.at(v_lo, bins, local[:, 1])
    np.maximum.at(v_hi, bins, local[:, 1])
    filled = np.isfinite(h_hi)
    return ShapeContext(
        local=local,
        normals=dec.normals @ dec.frame[:3, :3],
        lo=lo,
        ext=ext,
        half_u=max(abs(lo[0]), abs(hi[0]), 1e-3),
        half_v=max(abs(lo[1]), abs(hi[1]), 1e-3),
        height=max(float(local[:, 2].max()), 1e-3),
        radial=radial,
        rmax=max(float(radial.max()), 1e-3),
        bins=bins,
        prof_h=np.where(filled, h_hi, 0.0),
        prof_w=np.where(filled, v_hi - v_lo, 0.0),
    )


def patch_features(dec: Decomposition) -> FloatArray:
    """Shape-context features of every patch (rows in patch-index order)."""
    sc = dec.context
    local, nloc, lo, ext = sc.local, sc.normals, sc.lo, sc.ext
    half_u, half_v, height, rmax = sc.half_u, sc.half_v, sc.height, sc.rmax
    prof_h, prof_w = sc.prof_h, sc.prof_w
    diag = float(np.linalg.norm(ext))
    patch = dec.patch
    n_patches = int(patch.max()) + 1
    count = np.bincount(patch, minlength=n_patches).astype(np.float64)

    def per_patch(values: FloatArray) -> FloatArray:  # (N, d) -> (n_patches, d) sums
        return np.stack([np.bincount(patch, v, n_patches) for v in values.T], axis=1)

    c = per_patch(local) / count[:, None]
    nm = per_patch(nloc) / count[:, None]
    nm /= np.maximum(np.linalg.norm(nm, axis=1), 1e-9)[:, None]
    d = local - c[patch]
    cov = per_patch(np.einsum("ni,nj->nij", d, d).reshape(-1, 9)).reshape(-1, 3, 3)
    cov /= np.maximum(count - 1, 1)[:, None, None]
    ev = np.where(count[:, None] >= 3, np.linalg.eigvalsh(cov)[:, ::-1], 0.0)
    ev = np.maximum(ev, 0)
    lo_p, hi_p = _patch_boxes(patch, n_patches, local)
    b = np.clip((c[:, 0] - lo[0]) / ext[0] * 10, 0, 9).astype(np.int64)
    radius = np.linalg.norm(c[:, :2], axis=1)
    rdir = c[:, :2] / np.maximum(radius, 1e-9)[:, None]
    spread = np.sqrt(ev) / diag
    return np.column_stack(
        [
            c[:, 0] / half_u,
            np.abs(c[:, 1]) / half_v,
            c[:, 2] / height,
            radius / rmax,
            nm[:, 2],
            nm[:, 0],
            np.abs(nm[:, 1]),
            np.einsum("ij,ij->i", nm[:, :2], rdir),
            spread,
            ev[:, 2] / np.maximum(ev.sum(axis=1), 1e-12),
            (hi_p[:, 2] - lo_p[:, 2]) / height,
            (hi_p[:, 0] - lo_p[:, 0]) / ext[0],
            count / len(patch),
            prof_h[b] / height,
            prof_w[b] / max(ext[1], 1e-3),
            np.broadcast_to(
                [ext[0], ext[1], ext[2], ext[2] / ext[0], ext[1] / ext[0]], (n_patches, 5)
            ),
            lo_p[:, 2] / height,
            hi_p[:, 2] / height,
        ]
    )


N_POINT_FEATURES = 16


def point_features(
    dec: Decomposition,
    patch_scores: FloatArray,
    points: FloatArray | None = None,
    nearest: npt.NDArray[np.int64] | None = None,
) -> FloatArray:
    """Per point: its shape context (``N_POINT_FEATURES`` columns: position along / across /
    up, radial distance, normal, the height and width profile at its place along the object,
    the object's extents), then the SVM decision values of its patch.  Across is signed (the
    position and the normal's component): the frame's u is turned towards the taller end, so
    v = up × u tells an object's two long sides apart (a towel's hanging loop is on one).

    The points are the decomposition's own (down-sampled) ones, or ``points`` (full
    resolution), each taking the normal and the patch of its ``nearest`` down-sampled point;
    the object's extents and profiles are always the decomposition's."""
    sc = dec.context
    if points is None:
        local, nloc, patch = sc.local, sc.normals, dec.patch
    else:
        if nearest is None:
            _, nearest = cKDTree(dec.points).query(points, k=1)
        local, nloc, patch = _local(points, dec.frame), sc.normals[nearest], dec.patch[nearest]
    radial = row_norms(local[:, :2])
    rdir = local[:, :2] / np.maximum(radial, 1e-9)[:, None]
    ext = sc.ext
    bins = np.clip(((local[:, 0] - sc.lo[0]) / ext[0] * 10).astype(np.int64), 0, 9)
    shape = np.array([ext[0], ext[1], ext[2], ext[2] / ext[0], ext[1] / ext[0]])
    own = np.column_stack(
        [
            local[:, 0] / sc.half_u,
            (local[:, 0] - sc.lo[0]) / ext[0],
            local[:, 1] / sc.half_v,
            local[:, 2] / sc.height,
            radial / sc.rmax,
            nloc[:, 2],
            nloc[:, 0],
            nloc[:, 1],
            np.einsum("ij,ij->i", nloc[:, :2], rdir),
            sc.prof_h[bins] / sc.height,
            sc.prof_w[bins] / ext[1],
            np.broadcast_to(shape, (len(local), len(shape))),
        ]
    )
    return np.hstack([own, patch_scores[patch]])


N_POINT_DISTANCES = 3


def point_distances(dec: Decomposition, points: FloatArray) -> FloatArray:
    """Per point, in metres (``N_POINT_DISTANCES`` columns): how far it lies from the
    decomposition's two ends along u and below its top.  :func:`point_features` gives these
    as fractions of the object's extents; the context model reads both, since where a band
    such as a book's spine or a box's base ends is a distance more than a fraction."""
    sc = dec.context
    local = _local(points, dec.frame)
    return np.column_stack(
        [local[:, 0] - sc.lo[0], sc.lo[0] + sc.ext[0] - local[:, 0], sc.height - local[:, 2]]
    )


def context_inputs(
    dec: Decomposition, points: FloatArray, refiner_inputs: FloatArray, context: FloatArray
) -> FloatArray:
    """The context model's inputs for ``points``: the refiner's (from :func:`point_features`),
    the points' distances (:func:`point_distances`), then their context features
    (:func:`~graspaff_perception.refine.context_features`)."""
    return np.hstack([refiner_inputs, point_distances(dec, points), context])


# -- the stage ------------------------------------------------------------------------------


@dataclass(frozen=True)
class ModelSet:
    """One trained set of the region models: the patch SVM, the refiner that reads its scores
    and the context model that reads the refiner (None where switched off)."""

    svm: RbfSvm
    refiner: PointEnsemble | None
    context: PointTrees | None


def set_folder(name: str) -> Path:
    """The folder of a ``more_sets`` entry: a bare name is one of the package's models/."""
    path = Path(name)
    return MODEL_DIR / path if len(path.parts) == 1 and not path.is_absolute() else path


class Patches:
    """The ``regionsFromCloud`` implementation."""

    def __init__(self, config: PatchesConfig) -> None:
        if config.draws < 1:
            raise ConfigError(f"regions.draws must be at least 1, got {config.draws}")
        n_sets = 1 + len(config.more_sets)
        if config.draws < n_sets:
            raise ConfigError(
                f"regions.draws={config.draws}: the {n_sets} model sets (the shipped or named "
                f"files and regions.more_sets={list(config.more_sets)}) read a draw each at "
                f"least; set regions.draws={n_sets} or more, or regions.more_sets=[]"
            )
        self.config = config
        self.simulator_truth: tuple[str, ...] = ("segmentation",) if config.use_sim_mask else ()
        self.sets: list[ModelSet] = []
        self.model_error = ""  # why the stage cannot run (missing or unusable model files)
        first = self._model_set(
            Path(config.model) if config.model else DEFAULT_SVM,
            Path(config.refiner) if config.refiner else DEFAULT_REFINER,
            Path(config.context_model) if config.context_model else DEFAULT_CONTEXT,
            "",
        )
        if first is None:
            return
        self.sets.append(first)
        for name in config.more_sets:
            folder = set_folder(name)
            where = f" (regions.more_sets entry {name!r})"
            svm, refiner, context = (folder / f for f in SET_FILES)
            more = self._model_set(svm, refiner, context, where)
            if more is None:
                return
            for what, a, b in (
                ("SVM", first.svm, more.svm),
                ("refiner", first.refiner, more.refiner),
            ):
                if a is not None and b is not None and not np.array_equal(a.classes, b.classes):
                    self.model_error = (
                        f"the {what} in {folder}{where} gives regions other than the first "
                        f"set's ({first.svm.classes.tolist()})"
                    )
                    return
            self.sets.append(more)

    # the first set's models, for callers that read them (None where missing)
    @property
    def svm(self) -> RbfSvm | None:
        return self.sets[0].svm if self.sets else None

    @property
    def refiner(self) -> PointEnsemble | None:
        return self.sets[0].refiner if self.sets else None

    @property
    def context(self) -> PointTrees | None:
        return self.sets[0].context if self.sets else None

    def _model_set(
        self, path: Path, refiner_path: Path, context_path: Path, where: str
    ) -> ModelSet | None:
        """The models of one set as the config switches them on, or None with
        :attr:`model_error` saying why (``where`` names the config entry, if any)."""
        config = self.config
        if not path.exists():
            self.model_error = (
                f"no region SVM at {path}{where}; run `graspaff task=train_perception`"
            )
            return None
        try:
            check_model_file(path)
            svm, _ = RbfSvm.load(path)
        except (OSError, ValueError, KeyError, zipfile.BadZipFile, ModelFileError) as exc:
            self.model_error = f"unreadable region SVM {path}{where}: {type(exc).__name__}: {exc}"
            return None
        if not config.refine:
            return ModelSet(svm, None, None)
        n_scores = len(svm.classes)
        refiner = self._point_model(
            PointEnsemble,
            refiner_path,
            f"region refiner{where}",
            N_POINT_FEATURES + n_scores,
            f"{N_POINT_FEATURES} per point + {n_scores} SVM scores of {path.name}",
            "regions.refine",
        )
        if refiner is None:
            return None
        if not config.context:
            return ModelSet(svm, refiner, None)
        n_context = n_context_features(len(refiner.classes))
        context = self._point_model(
            PointTrees,
            context_path,
            f"region context model{where}",
            refiner.n_features + N_POINT_DISTANCES + n_context,
            f"the refiner's {refiner.n_features} inputs + {N_POINT_DISTANCES} distances + "
            f"{n_context} context features",
            "regions.context",
        )
        if context is None:
            return None
        if not np.array_equal(context.classes, refiner.classes):
            self.model_error = (
                f"region context model {context_path}{where} gives regions "
                f"{context.classes.tolist()}, the refiner {refiner.classes.tolist()}"
            )
            return None
        return ModelSet(svm, refiner, context)

    def _point_model(
        self, kind: type[M], path: Path, what: str, n_features: int, layout: str, switch: str
    ) -> M | None:
        """The ``kind`` of model saved at ``path``, or None with :attr:`model_error` saying
        why."""
        retrain = "run `graspaff task=train_perception task.cnn=false`"
        if not path.exists():
            self.model_error = f"no {what} at {path}; {retrain} or set {switch}=false"
            return None
        try:
            check_model_file(path)
            model, _ = kind.load(path)
        except (OSError, ValueError, KeyError, zipfile.BadZipFile, ModelFileError) as exc:
            self.model_error = f"unreadable {what} {path}: {type(exc).__name__}: {exc}"
            return None
        if model.n_features != n_features:
            self.model_error = (
                f"{what} {path} takes {model.n_features} features, expected {n_features} "
                f"({layout}); {retrain}"
            )
            return None
        return model

    def __call__(self, frame: CameraFrame) -> Regions | NoResult:
        return self.run(frame)[0]

    def run(self, frame: CameraFrame) -> tuple[Regions | NoResult, dict[str, Any]]:
        """The regions, and the intermediate results (object points, pixels, patches)."""
        info: dict[str, Any] = {}
        bad = check_frame(frame, STAGE)
        if bad is not None:
            return bad, info
        if self.model_error:
            return NoResult(STAGE, "no model", self.model_error), info
        target = segment_target(frame, self.config)
        if isinstance(target, NoResult):
            return target, info
        pts = target.points
        info["points"], info["pixels"] = pts, target.pixels
        dec, point_labels, confidence = self.label(target, frame.extrinsics[:3, 3])
        info["decomposition"] = dec
        if self.config.smooth_k > 1 and len(pts) > self.config.smooth_k:
            _, nb = cKDTree(pts).query(pts, k=self.config.smooth_k)
            votes = np.stack([(point_labels[nb] == r).sum(1) for r in (1, 2, 3)], 1)
            point_labels = np.argmax(votes, axis=1) + 1
        if self.config.clean_components:
            point_labels = clean_components(
                pts,
                point_labels,
                self.config.component_radius_m,
                self.config.component_min_share,
                self.config.component_max_stray,
                confidence,
                self.config.component_max_confidence,
                self.config.region_min_share,
                self.config.region_min_confidence,
                self.config.component_min_main,
            )
        if self.config.fill_islands:
            point_labels = fill_islands(
                pts,
                target.pixels,
                point_labels,
                np.asarray(frame.depth).shape,
                self.config.component_radius_m,
                self.config.island_ring_px,
                self.config.component_max_stray,
                self.config.island_far_m,
            )
        if self.config.snap_planes:
            point_labels = snap_boundaries(
                pts,
                point_labels,
                self.config.snap_radius_m,
                self.config.snap_band_m,
                self.config.snap_min_agree,
                self.config.snap_margin_m,
            )
        info["point_labels"] = point_labels
        eye = frame.extrinsics[:3, 3]
        found = regions_from_labels(
            pts, point_labels, eye, self.config.min_region_points, target.support_z
        )
        return found, info

    def label(
        self, target: Target, eye: FloatArray
    ) -> tuple[Decomposition, npt.NDArray[np.int64], FloatArray]:
        """Label every (full-resolution) point of the target: the SVM label of its nearest
        down-sampled point's patch, or the refiner's from the point's own features and that
        patch's SVM scores; the points it was unsure of (largest probability under
        ``context_below``) re-read by the context model when there is one.  Each model's
        scores are averaged over ``draws`` decompositions of differently down-sampled points
        (where a draw puts a patch, the object's ends and its frame moves a boundary that
        the models place from them by a pixel or two), draw k read by model set k mod the
        number of sets (each set's mistakes are its training's own).  Also the first draw's
        decomposition and each label's confidence (the last model's probability; 0 for SVM
        labels)."""
        assert self.sets
        pts = target.points
        read = []  # (its set, the draw's decomposition, nearest down-sampled point, SVM scores)
        for k in range(self.config.draws):
            models = self.sets[k % len(self.sets)]
            d, near = self._draw(target, eye, self.config.seed + k)
            read.append((models, d, near, models.svm.decision(patch_features(d))))
        dec = read[0][1]
        if not self.config.refine:
            votes = np.mean([scores[d.patch[near]] for _, d, near, scores in read], axis=0)
            return dec, self.sets[0].svm.classes[np.argmax(votes, axis=1)], np.zeros(len(pts))
        xs, probs = [], []
        for models, d, near, scores in read:
            assert models.refiner is not None
            xs.append(point_features(d, scores, pts, near))
            probs.append(models.refiner.probabilities(xs[-1]))
        prob = np.mean(probs, axis=0)
        assert self.refiner is not None
        classes = self.refiner.classes
        if not self.config.context:
            return dec, classes[np.argmax(prob, axis=1)], prob.max(axis=1)
        ctx = context_features(pts, target.pixels, prob)
        mixed = prob.copy()
        unsure = unsure_points(prob, ctx, self.config.context_below)
        if unsure.any():
            reread = []
            for (models, d, *_), x in zip(read, xs, strict=True):
                assert models.context is not None
                inputs = context_inputs(d, pts[unsure], x[unsure], ctx[unsure])
                reread.append(models.context.probabilities(inputs))
            mixed[unsure] = np.mean(reread, axis=0)
        labels = keep_regions(
            classes[np.argmax(prob, axis=1)],
            classes[np.argmax(mixed, axis=1)],
            self.config.min_patch_points,
        )
        return dec, labels, mixed[np.arange(len(pts)), np.searchsorted(classes, labels)]

    def _draw(
        self, target: Target, eye: FloatArray, seed: int
    ) -> tuple[Decomposition, npt.NDArray[np.int64]]:
        """One draw: the target's points down-sampled with ``seed`` and decomposed (its
        k-means seeded alike), and the down-sampled point nearest each full-resolution
        point."""
        config = replace(self.config, seed=seed)
        dec = decompose(
            downsample(target.points, config.max_points, seed),
            eye,
            config,
            support_z=target.support_z,
        )
        _, near = cKDTree(dec.points).query(target.points, k=1)
        return dec, near


def keep_regions(
    before: npt.NDArray[np.int64], after: npt.NDArray[np.int64], min_points: int
) -> npt.NDArray[np.int64]:
    """``after`` (a re-labelling of ``before``), except that a region that had at least
    ``min_points`` points before and has fewer after keeps its points: the context stage may
    move a region's boundary but not take the region away (a thin band seen edge-on is a
    region, and a missing one costs the most in d_h)."""
    out = after.copy()
    for r in np.unique(before):
        was = before == r
        if was.sum() >= min_points and (after == r).sum() < min_points:
            out[was] = r
    return out


def regions_from_labels(
    points: FloatArray,
    labels: npt.NDArray[np.int64],
    eye: FloatArray,
    min_points: int,
    support_z: float | None = None,
) -> Regions | NoResult:
    """One :class:`Region` per label 1-3 with at least ``min_points`` points: its points, its
    PCA plane's centroid and normal (turned towards the camera at ``eye``); the object's
    ``points`` and ``support_z`` go with them."""
    regions: dict[int, Region] = {}
    for r in (1, 2, 3):
        rp = points[labels == r]
        if len(rp) < min_points:
            continue
        plane = pca_plane(rp)
        normal = plane.normal if plane.normal @ (eye - plane.centroid) >= 0 else -plane.normal
        regions[r] = Region(label=r, points=rp, normal=normal, centroid=plane.centroid)
    if not regions:
        return NoResult(STAGE, "no patches", "no region had enough points")
    return Regions(regions, object_points=points, support_z=support_z)


def clean_components(
    points: FloatArray,
    labels: npt.NDArray[np.int64],
    radius: float,
    min_share: float = 0.5,
    max_stray: float = 1.0,
    confidence: FloatArray | None = None,
    max_confidence: float = 1.0,
    min_region: float = 0.0,
    min_region_confidence: float = 0.0,
    min_main: int = 0,
) -> npt.NDArray[np.int64]:
    """Relabel strays with the label most common among their neighbours.

    A stray is a small disconnected piece of a region (less than ``min_share`` of that region's
    largest piece and less than ``max_stray`` of all the points) of which the labeller was not
    sure (mean ``confidence`` at most ``max_confidence``: real regions have small separate
    pieces too, seen past an edge or through a gap), or a whole region of less than
    ``min_region`` of the points with a mean confidence under ``min_region_confidence``.
    A region whose largest piece has fewer than ``min_main`` points keeps all its pieces: it
    is specks throughout (a ball's lowest band seen edge-on), not a main piece with strays."""
    labels = labels.copy()
    tree = cKDTree(points)
    conf = np.zeros(len(points)) if confidence is None else confidence

    def relabel(members: npt.NDArray[np.int64], r: int) -> None:
        nb = tree.query_ball_point(points[members], radius * 2)
        others = np.concatenate([labels[np.asarray(n, dtype=np.int64)] for n in nb])
        others = others[others != r]
        if not len(others):  # an isolated piece: its nearest points, however far
            k = min(len(points), len(members) + 8)
            _, near = tree.query(points[members], k=k)
            others = labels[np.asarray(near).ravel()]
            others = others[others != r]
        if len(others):
            labels[members] = np.bincount(others, minlength=4).argmax()

    for r in (1, 2, 3):
        idx = np.flatnonzero(labels == r)
        if len(idx) < 2:
            continue
        if len(idx) < min_region * len(points) and conf[idx].mean() < min_region_confidence:
            relabel(idx, r)
            continue
        comps = euclidean_clusters(points[idx], radius)
        big = len(comps[0])
        if big < min_main:
            continue
        for c in comps[1:]:
            if len(c) >= min_share * big or len(c) >= max_stray * len(points):
                continue
            if conf[idx[c]].mean() <= max_confidence:
                relabel(idx[c], r)
    return labels


def fill_islands(
    points: FloatArray,
    pixels: npt.NDArray[np.int64],
    labels: npt.NDArray[np.int64],
    shape: tuple[int, ...],
    radius: float,
    ring: int = 2,
    max_share: float = 0.05,
    far_m: float = np.inf,
) -> npt.NDArray[np.int64]:
    """Give each island the label most common around it.

    An island is a piece of a region in the image (8-connected pixels of one label, not the
    region's largest piece, under ``max_share`` of the points) whose ring of ``ring`` pixels
    is all target pixels, each within ``2.5 * radius`` of the piece in 3-D.  A true small
    piece of a region is seen past an edge (its ring touches the background or the image's
    border) or through a gap (a depth step); a piece that other surfaces surround at its own
    depth is a mislabel, however sure the labeller was of it.  So is a piece at least two
    pixels wide both ways and more than ``far_m`` from its region's largest piece, even where
    its ring touches the background: a blob on another region's surface across the object
    from its own (a phone's side label on the far corner of its top face), not a face seen
    edge-on (a line a pixel wide, which such pieces at the silhouette are).  It takes the
    label most common in its ring's target pixels, other than its own.  ``pixels`` are the
    points' (row, column) in an image of ``shape``."""
    labels = labels.copy()
    if not len(points):
        return labels
    # work in the target's image box grown by the ring (clipped at the image's border)
    top, left = np.maximum(pixels.min(axis=0) - ring, 0)
    bottom, right = np.minimum(pixels.max(axis=0) + ring + 1, shape[:2])
    h, w = bottom - top, right - left
    rows, cols = pixels[:, 0] - top, pixels[:, 1] - left
    index = np.full((h, w), -1, np.int64)
    index[rows, cols] = np.arange(len(points))
    image = np.zeros((h, w), np.int64)
    image[rows, cols] = labels
    square = np.ones((2 * ring + 1,) * 2, bool)
    block = np.ones((2, 2), bool)
    for r in (1, 2, 3):
        pieces, n = ndimage.label(image == r, structure=np.ones((3, 3), bool))
        if n < 2:
            continue
        sizes = np.bincount(pieces.ravel(), minlength=n + 1)[1:]
        largest = int(np.argmax(sizes)) + 1
        main: cKDTree | None = None  # the largest piece's points, indexed when first needed
        for k, (box_rows, box_cols) in enumerate(ndimage.find_objects(pieces), start=1):
            if k == largest or sizes[k - 1] > max_share * len(points):
                continue
            r0, r1 = box_rows.start - ring, box_rows.stop + ring
            c0, c1 = box_cols.start - ring, box_cols.stop + ring
            if r0 < 0 or c0 < 0 or r1 > h or c1 > w:
                continue  # at the image's border: what lies beyond was not seen
            window = (slice(r0, r1), slice(c0, c1))
            piece = pieces[window] == k
            around = index[window][ndimage.binary_dilation(piece, square) & ~piece]
            members = index[window][piece]
            # a blob (it holds a 2 x 2 block; a line a pixel wide does not) far from the
            # largest piece
            far = bool(np.isfinite(far_m)) and ndimage.binary_erosion(piece, block).any()
            if far:
                if main is None:
                    main = cKDTree(points[index[pieces == largest]])
                far = main.query(points[members])[0].min() > far_m
            if far:
                around = around[around >= 0]
            if not len(around) or (around < 0).any():
                continue  # seen past an edge (or nothing of the target around it)
            gap, _ = cKDTree(points[members]).query(points[around])
            if gap.max() > 2.5 * radius:
                continue  # seen through a gap
            others = labels[around]
            others = others[others != r]
            if len(others):
                new = np.bincount(others, minlength=4).argmax()
                labels[members] = new
                image[window][piece] = new  # later regions see the island filled
    return labels


def snap_boundaries(
    points: FloatArray,
    labels: npt.NDArray[np.int64],
    radius: float,
    band: float,
    min_agree: float = 0.95,
    margin: float = 0.0005,
    min_boundary: int = 8,
) -> npt.NDArray[np.int64]:
    """Put the points near each boundary on the side of the plane that best separates the two
    regions there.

    An object's parts meet along planar cuts (a box's lid, a ball's bands, a knife's blade
    and handle), and a labeller's mistakes there are a jagged line or a blob of one region
    across the cut.  For each pair of regions whose points come within ``radius`` of each
    other at ``min_boundary`` points or more, the plane that best separates their points
    within ``band`` of those places (:func:`separating_plane`) is the cut when it puts at
    least ``min_agree`` of them on their own side; the others, if farther than ``margin``
    from it, take the label of the side they lie on.  A boundary no plane fits so well (a
    plate's rings, a handle's joint seen whole) keeps its labels.  The planes are fitted to
    the labels as they came in, each pair's independently."""
    out = labels.copy()
    if len(points) < 2:
        return out
    pairs = cKDTree(points).query_pairs(radius, output_type="ndarray")
    if not len(pairs):
        return out
    pair_labels = np.sort(labels[pairs], axis=1)  # (lower, higher) label of each pair
    for a, b in ((1, 2), (1, 3), (2, 3)):
        where = np.unique(pairs[(pair_labels[:, 0] == a) & (pair_labels[:, 1] == b)])
        if len(where) < min_boundary:
            continue
        both = np.flatnonzero((labels == a) | (labels == b))
        gap, _ = cKDTree(points[where]).query(points[both], distance_upper_bound=band)
        near = both[np.isfinite(gap)]
        side = labels[near] == a
        normal, offset = separating_plane(points[near], side)
        distance = points[near] @ normal - offset
        if np.mean((distance > 0) == side) < min_agree:
            continue
        move = np.abs(distance) > margin
        out[near[move]] = np.where(distance[move] > 0, a, b)
    return out


def downsample(points: FloatArray, max_points: int, seed: int = 0) -> FloatArray:
    """At most ``max_points``: a voxel grid sized to hit the budget, then random thinning."""
    if len(points) <= max_points:
        return points
    ext = np.ptp(points, axis=0)
    voxel = float(np.sqrt(np.prod(np.sort(ext)[1:]) / max_points)) if ext.max() > 0 else 0.0
    idx = voxel_downsample(points, voxel * 0.8)
    out = points[idx]
    if len(out) > max_points:
        out = out[np.random.default_rng(seed).choice(len(out), max_points, replace=False)]
    return out
