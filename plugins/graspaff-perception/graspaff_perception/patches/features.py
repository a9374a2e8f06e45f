"""What the region models read of a decomposition: the object's canonical frame, then the
shape-context features of every patch and of every point.

The canonical frame has its origin at the support under the centre of the object's footprint
rectangle, up = z and u along the long side, towards the taller end.  The object's extents in
it leave out the bumps that stand out of a box-like object's straight ends
(``trim_end_bumps``).  Patch features (position in that frame, normal, spread, local
cross-section, object extents) feed the patch SVM; point features, the patch's SVM scores
and the point's distances from the object's ends feed the refiner and the context model.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
from scipy.spatial import ConvexHull, QhullError, cKDTree

from graspaff.types import FloatArray
from graspaff_perception.geometry import UP, BoolArray, group_boxes, percentile, row_norms
from graspaff_perception.patches.config import FeaturesConfig

if TYPE_CHECKING:
    from graspaff_perception.patches.decompose import Decomposition


# -- the canonical frame --------------------------------------------------------------------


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


def object_frame(
    points: FloatArray, support_z: float, config: FeaturesConfig
) -> tuple[FloatArray, BoolArray | None]:
    """The canonical frame of an object's points and the points that set its extents (None:
    all).  With ``trim_end_bumps`` the frame is refitted without the end bumps, and its ends
    are then found again."""
    frame = canonical_frame(points, support_z)
    if not config.trim_end_bumps:
        return frame, None
    bumps = end_bumps(_local(points, frame), config.end_bump_min_m)
    if not bumps.any():
        return frame, None
    frame = canonical_frame(points[~bumps], support_z)
    return frame, ~end_bumps(_local(points, frame), config.end_bump_min_m)


# -- the features ---------------------------------------------------------------------------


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
    lo_p, hi_p = group_boxes(patch, n_patches, local)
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
