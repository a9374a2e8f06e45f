"""Candidate grasps from a patch and a labelled surface: the geometry every grasp planner here
shares.  Conventions follow :class:`graspaff.types.GripperPose`: rotation columns are the
approach (x), the closing axis (y) and z = x x y.

:func:`grasp_candidates` is given the patch to hold and, optionally, the object's surface with
region labels and outward normals (:class:`SurfaceContext`).  The surface is either the
simulator's labelled mesh (``graspaff_sapien``'s planner for ground-truth runs) or what the camera
saw, labelled by ``regionsFromCloud`` (``grasp_pose=antipodal``).

* Ring-like patches (a rim: the centroid lies far from every point) get a top pinch on the wall
  at the point nearest the robot, closing radially.
* A tall patch standing well above the support is grasped from the side (approach from the
  robot, tilted down a little so the forearm stays above the support), closing horizontally
  across it.
* Otherwise top grasps: for scanned horizontal closing directions, the chord the pads would
  close on (the surface within the pads' footprint and height band, not only the patch) must fit
  the gripper, face the pads at both ends (antipodal) and end in the target region.
* A patch wider than the gripper opening in every candidate direction gives
  ``NoResult("extractGraspPose", "too_wide")``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspaff.types import FloatArray, Gripper, GripperPose, NoResult


@dataclass(frozen=True)
class GraspPoseParams:
    max_width_m: float = 0.085  # widest patch the gripper closes on (PR2 opening 0.09 m)
    finger_clearance_m: float = 0.0015  # lowest fingertip point above the support, at least
    # How far the closed fingertips reach past the tool point along the approach: the PR2's
    # fingers swing forward as they close, reach(w) = fingertip_reach_m - fingertip_reach_k w^2
    # (measured on the prepared URDF: 19.3 mm closed, 6.7 mm at 8.2 cm).
    fingertip_reach_m: float = 0.0193
    fingertip_reach_k: float = 1.87
    pad_half_width_m: float = 0.011  # half the pad's extent across the closing axis
    antipodal_cos: float = 0.8  # mean |normal . closing axis| at each end of the chord
    contact_max_tilt: float = 0.7  # |normal_z| below this: a face a pad can press on
    pad_up_m: float = 0.02  # the pad's extent back from the tool point along the approach
    min_contact_fraction: float = 0.6  # of the chord's end points in the target region
    directions: int = 24  # horizontal closing directions scanned for top grasps
    alternates: int = 3  # further candidates (other directions, side/top) for retries
    offset_scan_m: float = 0.015  # pads slid this far along the patch to land on the region
    side_min_height_m: float = 0.05  # patches this tall (and high enough) get side grasps
    side_min_elevation_m: float = 0.025  # patch centroid above the support for a side grasp
    side_tilt_rad: float = 0.26  # approach tilted down by this much on side grasps
    pre_grasp_offset_m: float = 0.10
    rim_depth_m: float = 0.012  # how far below a rim's top the pads close
    rim_max_height_m: float = 0.04  # a ring-shaped patch taller than this is a wall
    thin_width_m: float = 0.03  # features this narrow (and not taller than below) get top pinches
    thin_max_height_m: float = 0.09

    @classmethod
    def for_gripper(cls, gripper: Gripper, **overrides: float) -> GraspPoseParams:
        """The parameters that match ``gripper`` (``overrides`` for any other field)."""
        fields = {
            "max_width_m": min(0.085, gripper.max_opening_m - 0.005),
            "fingertip_reach_m": gripper.tip_reach_m,
            "fingertip_reach_k": gripper.tip_reach_k,
            "pad_half_width_m": gripper.pad_half_width_m,
            "pad_up_m": gripper.pad_length_m,
            **overrides,
        }
        return cls(**fields)  # type: ignore[arg-type]

    def reach(self, width: float) -> float:
        return max(self.fingertip_reach_m - self.fingertip_reach_k * width * width, 0.0)


def _frame(approach: FloatArray, closing: FloatArray) -> FloatArray:
    x = approach / np.linalg.norm(approach)
    y = closing - x * float(closing @ x)
    y /= np.linalg.norm(y)
    return np.column_stack([x, y, np.cross(x, y)])


def _narrowest(horiz: FloatArray) -> tuple[FloatArray, float]:
    """The horizontal direction across which the patch is narrowest (PCA's minor axis, or a
    scanned direction where the principal axes are degenerate, e.g. a square lid)."""
    _evals, evecs = np.linalg.eigh(np.cov(horiz.T))
    best = evecs[:, 0]
    w_best = float(np.ptp(horiz @ best))
    for a in np.linspace(0.0, np.pi, 24, endpoint=False):
        d = np.array([np.cos(a), np.sin(a)])
        w = float(np.ptp(horiz @ d))
        if w < w_best - 1e-4:
            best, w_best = d, w
    return np.append(best, 0.0), w_best


def _thin_top(horiz: FloatArray, hz: float, p: GraspPoseParams) -> bool:
    """A thin, not too tall feature (a handle, a neck): pinch it from the top."""
    if len(horiz) < 3 or hz > p.thin_max_height_m:
        return False
    return _narrowest(horiz)[1] <= p.thin_width_m


def _ring(horiz: FloatArray, radial: FloatArray, hz: float, p: GraspPoseParams) -> bool:
    """A rim: a low band whose centroid lies in a hole (far from every point), with points
    all round it (a curved wall or two faces of a box seen from one side are not a ring)."""
    if not (radial.min() > 0.015 and radial.mean() > 0.02) or hz > p.rim_max_height_m:
        return False
    sectors = np.unique((np.arctan2(horiz[:, 1], horiz[:, 0]) + np.pi) // (np.pi / 6))
    return len(sectors) >= 10


def _side(
    c: FloatArray, side_dir: FloatArray, side_close: FloatArray, width: float, p: GraspPoseParams
) -> GripperPose:
    t = p.side_tilt_rad
    approach = side_dir * np.cos(t) + np.array([0.0, 0.0, -np.sin(t)])
    return GripperPose(c.copy(), _frame(approach, side_close), p.pre_grasp_offset_m, width)


@dataclass(frozen=True)
class SurfaceContext:
    """The whole object's surface samples (world) with their region labels: lets the pose
    check where the pads would land (the chord across the object, not just the patch)."""

    points: FloatArray
    labels: np.ndarray
    normals: FloatArray | None = None  # outward surface normals (world), when known


@dataclass(frozen=True)
class _Chord:
    width: float
    center: float  # offset of the chord's midpoint along the closing direction
    in_region: float  # fraction of the chord's end points in the target region


def _by_height(ctx: SurfaceContext) -> SurfaceContext:
    order = np.argsort(ctx.points[:, 2], kind="stable")
    normals = ctx.normals[order] if ctx.normals is not None else None
    return SurfaceContext(ctx.points[order], ctx.labels[order], normals)


@dataclass(frozen=True)
class _Spans:
    """The surface seen along every scanned closing direction, for :func:`_first_chords`.

    ``ctx``'s rows ``rows`` (ordered by height) hold every band; band ``k`` is the run of those
    rows ``i0[k]:i1[k]``.  The samples (``di``, ``ri``: direction and row, by direction then row)
    are the rows within reach of the pads in each direction, with their offsets along it
    (``t``) and across it (``s``).  ``lo``, ``hi`` (direction, band, pad offset): the ends of
    the chord the pads meet; ``fits``: the chord has at least 4 samples and fits the gripper."""

    rows: slice
    d: FloatArray
    i0: np.ndarray
    i1: np.ndarray
    di: np.ndarray
    ri: np.ndarray
    t: FloatArray
    s: FloatArray
    lo: FloatArray
    hi: FloatArray
    fits: np.ndarray


def _spans(
    ctx: SurfaceContext,
    c: FloatArray,
    angles: FloatArray,
    offsets: FloatArray,
    bands: list[tuple[float, float]],
    p: GraspPoseParams,
) -> _Spans | None:
    """The chords' ends for every direction, band and pad offset at once (None when the bands
    hold fewer than 4 samples).  The strip across each direction is cut into cells by the
    pads' edges at every offset and the bands into runs of rows; the ends come from each
    (direction, run, cell)'s lowest and highest ``t``."""
    z = ctx.points[:, 2]
    first = int(np.searchsorted(z, min(b[0] for b in bands), side="left"))
    last = int(np.searchsorted(z, max(b[1] for b in bands), side="right"))
    m, n_dir = last - first, len(angles)
    if m < 4:
        return None
    rows = slice(first, last)
    i0 = np.searchsorted(z[rows], [b[0] for b in bands], side="left")
    i1 = np.searchsorted(z[rows], [b[1] for b in bands], side="right")
    edges = np.array(sorted({0, *i0.tolist(), *i1.tolist()} - {m}))
    n_run = len(edges)
    run_of_row = np.repeat(np.arange(n_run), np.diff(np.append(edges, m)))
    rel = ctx.points[rows] - c
    d = np.column_stack([np.cos(angles), np.sin(angles), np.zeros(n_dir)])
    perp = np.column_stack([-d[:, 1], d[:, 0], np.zeros(n_dir)])
    t_all, s_all = d @ rel.T, perp @ rel.T  # (directions, rows)
    h = p.pad_half_width_m
    cuts = np.unique(np.concatenate([offsets - h, offsets + h]))
    mids = np.concatenate([[cuts[0] - 1.0], 0.5 * (cuts[1:] + cuts[:-1]), [cuts[-1] + 1.0]])
    cover = np.abs(mids[:, None] - offsets[None, :]) <= h  # (cells, offsets), each a run
    n_cell = len(mids)
    di, ri = np.nonzero(np.abs(s_all) <= h + np.abs(offsets).max())
    t, s = t_all[di, ri], s_all[di, ri]
    key = (di * n_run + run_of_row[ri]) * n_cell + np.searchsorted(cuts, s)
    cells = n_dir * n_run * n_cell
    cell_min, cell_max = np.full(cells, np.inf), np.full(cells, -np.inf)
    np.minimum.at(cell_min, key, t)
    np.maximum.at(cell_max, key, t)
    cell_n = np.bincount(key, minlength=cells).astype(np.float64)
    # each offset's cells, then each band's runs, as [start, stop) pairs for reduceat
    first_cell = np.argmax(cover, axis=0)
    by_cell = np.column_stack([first_cell, first_cell + cover.sum(axis=0)]).ravel()
    shape = (n_dir, n_run, n_cell)
    run_lo = np.minimum.reduceat(cell_min.reshape(shape), by_cell, axis=2)[..., ::2]
    run_hi = np.maximum.reduceat(cell_max.reshape(shape), by_cell, axis=2)[..., ::2]
    run_n = np.add.reduceat(cell_n.reshape(shape), by_cell, axis=2)[..., ::2]
    run0, run1 = np.searchsorted(edges, i0), np.searchsorted(edges, i1)
    by_run = np.column_stack([run0, run1]).ravel()
    empty = (run1 <= run0)[None, :, None]

    def over_bands(ufunc: np.ufunc, values: FloatArray, none: float) -> FloatArray:
        padded = np.concatenate([values, np.full((n_dir, 1, len(offsets)), none)], axis=1)
        return np.where(empty, none, ufunc.reduceat(padded, by_run, axis=1)[:, ::2])

    lo = over_bands(np.minimum, run_lo, np.inf)  # (dir, band, offset)
    hi = over_bands(np.maximum, run_hi, -np.inf)
    count = over_bands(np.add, run_n, 0.0)
    fits = (count >= 4) & (hi - lo <= p.max_width_m)
    return _Spans(rows, d, i0, i1, di, ri, t, s, lo, hi, fits)


def _first_chords(
    ctx: SurfaceContext,
    c: FloatArray,
    angles: FloatArray,
    offsets: FloatArray,
    bands: list[tuple[float, float]],
    region: int,
    p: GraspPoseParams,
) -> list[tuple[_Chord, int, int] | None]:
    """For each horizontal closing direction at ``angles`` through ``c``, the first chord, over
    the height ``bands`` in order and then the pads' ``offsets`` across the direction in order,
    that fits the gripper and ends in ``region``: the chord, its band's index and its offset's
    index (None where there is none).  ``ctx`` is ordered by height.

    With the pads' centre at offset ``o`` and the band [z_lo, z_hi], the pads meet the surface
    samples within the pad's half width of ``o`` and in the band (a chord needs at least 4);
    the chord runs between the lowest and the highest ``t`` (the offset along the direction)
    among them, and its end points are those within 1.5 mm of either end.  With normals, a
    chord counts only if the sideways-facing end points at each end face the pads
    (antipodal); its share in ``region`` is that of its end points."""
    sp = _spans(ctx, c, angles, offsets, bands, p)
    if sp is None:
        return [None] * len(angles)
    labels = ctx.labels[sp.rows] == region
    facing: tuple[FloatArray, np.ndarray] | None = None
    if ctx.normals is not None:
        normals = ctx.normals[sp.rows]
        facing = (normals @ sp.d.T, np.abs(normals[:, 2]) < p.contact_max_tilt)
    segment = np.searchsorted(sp.di, np.arange(len(angles) + 1))
    out: list[tuple[_Chord, int, int] | None] = []
    for i in range(len(angles)):
        seg = slice(int(segment[i]), int(segment[i + 1]))
        rows, t, s = sp.ri[seg], sp.t[seg], sp.s[seg]
        found = None
        for k in np.flatnonzero(sp.fits[i].any(axis=1)):
            a, b = np.searchsorted(rows, [sp.i0[k], sp.i1[k]])
            cols = np.flatnonzero(sp.fits[i, k])
            lo, hi = sp.lo[i, k, cols], sp.hi[i, k, cols]
            ok, in_region = _chord_ends(
                rows[a:b], t[a:b], s[a:b], lo, hi, offsets[cols], labels, facing, i, p
            )
            if len(ok):
                j = int(ok[0])
                chord = _Chord(float(hi[j] - lo[j]), 0.5 * float(lo[j] + hi[j]), in_region[j])
                found = (chord, int(k), int(cols[j]))
                break
        out.append(found)
    return out


def _chord_ends(
    rows: np.ndarray,
    t: FloatArray,
    s: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    offsets: FloatArray,
    labels: np.ndarray,
    facing: tuple[FloatArray, np.ndarray] | None,
    direction: int,
    p: GraspPoseParams,
) -> tuple[np.ndarray, list[float]]:
    """Which of the chords from ``lo`` to ``hi`` (the pads at ``offsets``) end in the target
    region (``labels``, by row) and, with ``facing`` (by row: the normal . each direction,
    and whether the surface turns sideways), face the pads at both ends: their indices, and
    every chord's share of end points in the region.  ``rows``, ``t``, ``s``: the band's
    samples in the strip along the direction ``direction``."""
    lo_end, hi_end = lo + 0.0015, hi - 0.0015
    near = np.flatnonzero((t <= lo_end.max()) | (t >= hi_end.min()))
    rows, t_near = rows[near], t[near][:, None]
    pads = np.abs(s[near][:, None] - offsets) <= p.pad_half_width_m
    at_lo = pads & (t_near <= lo_end)
    at_hi = pads & (t_near >= hi_end)
    ends = at_lo | at_hi
    in_region = (ends & labels[rows, None]).sum(axis=0) / np.maximum(ends.sum(axis=0), 1)
    ok = np.flatnonzero(in_region >= p.min_contact_fraction)
    if len(ok) and facing is not None:
        n_d_rows, sideways = facing
        faces = sideways[rows, None]
        lo_side, hi_side = at_lo[:, ok] & faces, at_hi[:, ok] & faces
        n_lo, n_hi = lo_side.sum(axis=0), hi_side.sum(axis=0)
        n_d = n_d_rows[rows, direction]
        cos_lo = -(n_d @ lo_side) / np.maximum(n_lo, 1)
        cos_hi = (n_d @ hi_side) / np.maximum(n_hi, 1)
        antipodal = (
            (n_lo > 0) & (n_hi > 0) & (cos_lo >= p.antipodal_cos) & (cos_hi >= p.antipodal_cos)
        )
        ok = ok[antipodal]
    return ok, in_region.tolist()


def _blocked(ctx: SurfaceContext, c: FloatArray, d: FloatArray, z_top: float) -> bool:
    """Whether the object rises above ``z_top`` where the descending hand would be (``ctx``
    ordered by height)."""
    above = ctx.points[int(np.searchsorted(ctx.points[:, 2], z_top, side="right")) :]
    rel = above - c
    perp = np.array([-d[1], d[0], 0.0])
    return bool(np.any((np.abs(rel @ perp) <= 0.02) & (np.abs(rel @ d) <= 0.05)))


def _top_candidates(
    pts: FloatArray,
    c: FloatArray,
    support_z: float,
    to_obj: FloatArray,
    ctx: SurfaceContext,
    region: int,
    p: GraspPoseParams,
    check_blocking: bool = True,
) -> list[GripperPose]:
    """Top grasps closing across the object at the patch: every scanned direction whose chord
    fits the gripper and ends in the target region, narrowest first."""
    zmax = float(pts[:, 2].max())
    found: list[tuple[float, float, GripperPose]] = []
    offsets = np.array(sorted(np.arange(-p.offset_scan_m, p.offset_scan_m + 1e-9, 0.0025), key=abs))
    z_floor = support_z + p.finger_clearance_m  # the fingertips' lowest allowed point
    z_pref = min(float(c[2]), zmax - 0.01)
    # tool heights to try: the preferred depth first, then higher, then lower
    z_lo = z_floor + p.reach(0.0)
    z_scan = sorted(
        np.append(np.arange(z_lo, max(zmax - 0.002, z_lo), 0.0025), z_lo),
        key=lambda z: abs(z - z_pref),
    )
    heights = z_scan[:12]
    bands = [(float(z - p.reach(0.0)), float(z + p.pad_up_m)) for z in heights]
    angles = np.linspace(0.0, np.pi, p.directions, endpoint=False)
    surface = _by_height(ctx)
    chords = _first_chords(surface, c, angles, offsets, bands, region, p)
    for a, first in zip(angles, chords, strict=True):
        if first is None:
            continue
        d = np.array([np.cos(a), np.sin(a), 0.0])
        perp = np.array([-d[1], d[0], 0.0])
        ch, k, o = first
        c_o = c + perp * offsets[o]
        z = max(float(heights[k]), z_floor + p.reach(ch.width))
        if check_blocking and _blocked(surface, c_o + d * ch.center, d, z + p.pad_up_m + 0.005):
            continue
        center = ch.center
        if d @ np.array([-to_obj[1], to_obj[0], 0.0]) < 0:  # a consistent sign
            d, center = -d, -center
        pos = np.array([c_o[0], c_o[1], z]) + d * center
        rot = _frame(np.array([0.0, 0.0, -1.0]), d)
        found.append((ch.width, a, GripperPose(pos, rot, p.pre_grasp_offset_m, ch.width)))
    found.sort(key=lambda f: f[0])
    out: list[GripperPose] = []
    used: list[float] = []
    for _w, a, pose in found:  # alternates at least 30 degrees apart
        if all(abs(((a - b + np.pi / 2) % np.pi) - np.pi / 2) >= np.deg2rad(30) for b in used):
            out.append(pose)
            used.append(a)
    return out


def grasp_candidates(
    points: FloatArray,
    support_z: float,
    robot_xy: FloatArray,
    params: GraspPoseParams | None = None,
    context: SurfaceContext | None = None,
    region: int | None = None,
) -> list[GripperPose] | NoResult:
    """Gripper poses (world) for the patch ``points`` (N x 3, world), best first.

    With ``context`` (the object's labelled surface) and ``region``, top grasps close across
    the object where the pads would actually land (the chord through the patch) and only where
    both pads meet the target region; the tool point is centred on that chord and kept high
    enough that the closed fingertips stay above the support.  The later candidates are
    alternative closing directions (and the side/top alternative) a planner may retry with.
    """
    p = params or GraspPoseParams()
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[0] < 5 or not np.all(np.isfinite(pts)):
        return NoResult("extractGraspPose", "empty_region", f"{len(pts)} points")
    c = pts.mean(axis=0)
    zmax, zmin = float(pts[:, 2].max()), float(pts[:, 2].min())
    hz = zmax - zmin
    to_obj = c[:2] - np.asarray(robot_xy, dtype=float)[:2]
    to_obj = to_obj / max(np.linalg.norm(to_obj), 1e-9)
    horiz = pts[:, :2] - c[:2]
    radial = np.linalg.norm(horiz, axis=1)
    side_dir = np.array([to_obj[0], to_obj[1], 0.0])
    side_close = np.cross([0.0, 0.0, 1.0], side_dir)
    w_side = float(np.ptp(pts @ side_close))
    side_ok = w_side <= p.max_width_m and c[2] - support_z >= p.side_min_elevation_m
    thin = _thin_top(horiz, hz, p)
    out: list[GripperPose] = []
    if side_ok and hz >= p.side_min_height_m and not thin:
        out.append(_side(c, side_dir, side_close, w_side, p))
    elif _ring(horiz, radial, hz, p):  # a rim: pinch its wall
        top = pts[pts[:, 2] >= zmax - 0.01]
        near = top[np.argmin((top[:, :2] - c[:2]) @ to_obj)]
        r_dir = np.append(near[:2] - c[:2], 0.0)
        r_dir /= np.linalg.norm(r_dir)
        # the pads reach p.reach() below the tool point: keep their lower edge on the rim
        z = max(zmax - p.rim_depth_m, zmin + p.reach(0.01) + 0.002)
        z = min(z, zmax + 0.005)
        z = max(z, support_z + p.reach(0.01) + p.finger_clearance_m)
        rot = _frame(np.array([0.0, 0.0, -1.0]), r_dir)
        return [GripperPose(np.array([near[0], near[1], z]), rot, p.pre_grasp_offset_m, 0.01)]
    if context is not None and region is not None:
        # a thin feature (a handle) may have its object close above it: no blocking test
        out += _top_candidates(
            pts, c, support_z, to_obj, context, region, p, check_blocking=not thin
        )
    else:
        e_short, w_short = _narrowest(horiz)
        if w_short <= p.max_width_m:
            if e_short @ np.array([-to_obj[1], to_obj[0], 0.0]) < 0:  # a consistent sign
                e_short = -e_short
            z = max(
                min(float(c[2]), zmax - 0.01),
                support_z + p.reach(w_short) + p.finger_clearance_m,
            )
            rot = _frame(np.array([0.0, 0.0, -1.0]), e_short)
            out.append(GripperPose(np.array([c[0], c[1], z]), rot, p.pre_grasp_offset_m, w_short))
    if side_ok and not any(abs(g.approach[2]) < 0.7 for g in out):
        out.append(_side(c, side_dir, side_close, w_side, p))
    if not out:
        return NoResult(
            "extractGraspPose",
            "too_wide",
            f"no closing direction fits the {p.max_width_m} m opening with both pads on the "
            f"region (side width {w_side:.3f} m)",
        )
    return out[: 1 + p.alternates]


def grasp_pose_from_points(
    points: FloatArray,
    support_z: float,
    robot_xy: FloatArray,
    params: GraspPoseParams | None = None,
    context: SurfaceContext | None = None,
    region: int | None = None,
) -> GripperPose | NoResult:
    """The best of :func:`grasp_candidates`."""
    cands = grasp_candidates(points, support_z, robot_xy, params, context, region)
    return cands if isinstance(cands, NoResult) else cands[0]
