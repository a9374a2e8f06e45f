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


@dataclass(frozen=True)
class _Strip:
    """The surface along one closing direction ``d`` through ``c``: each sample's offset along
    ``d`` (``t``) and across it (``s``), height, label, and, with normals, ``normal . d`` and
    whether it faces sideways (a face a pad can press on)."""

    t: FloatArray
    s: FloatArray
    z: FloatArray
    labels: np.ndarray
    n_d: FloatArray | None
    side: np.ndarray | None


def _strip(
    ctx: SurfaceContext, c: FloatArray, d: FloatArray, half_width: float, p: GraspPoseParams
) -> _Strip:
    """The samples within ``half_width`` of the line through ``c`` along ``d``."""
    rel = ctx.points - c
    perp = np.array([-d[1], d[0], 0.0])
    s = rel @ perp
    keep = np.abs(s) <= half_width
    normals = ctx.normals[keep] if ctx.normals is not None else None
    return _Strip(
        t=rel[keep] @ d,
        s=s[keep],
        z=ctx.points[keep, 2],
        labels=ctx.labels[keep],
        n_d=normals @ d if normals is not None else None,
        side=np.abs(normals[:, 2]) < p.contact_max_tilt if normals is not None else None,
    )


def _strip_chords(
    st: _Strip,
    region: int,
    offsets: FloatArray,
    z_lo: float,
    z_hi: float,
    p: GraspPoseParams,
) -> list[_Chord | None]:
    """What the pads meet on ``st`` with their centre at each of ``offsets`` across it, within
    [z_lo, z_hi] (None where fewer than 4 samples lie under the pads)."""
    band = np.flatnonzero((st.z >= z_lo) & (st.z <= z_hi))
    t = st.t[band][:, None]
    sel = np.abs(st.s[band][:, None] - offsets[None, :]) <= p.pad_half_width_m
    count = sel.sum(axis=0)
    lo = np.where(sel, t, np.inf).min(axis=0, initial=np.inf)
    hi = np.where(sel, t, -np.inf).max(axis=0, initial=-np.inf)
    at_lo = sel & (t <= lo + 0.0015)
    at_hi = sel & (t >= hi - 0.0015)
    ends = at_lo | at_hi
    hits = (ends & (st.labels[band] == region)[:, None]).sum(axis=0)
    in_region = hits / np.maximum(ends.sum(axis=0), 1)
    if st.n_d is not None and st.side is not None:  # antipodal: pads press on faces across d
        side = st.side[band][:, None]
        lo_side, hi_side = at_lo & side, at_hi & side
        n_lo, n_hi = lo_side.sum(axis=0), hi_side.sum(axis=0)
        n_d = st.n_d[band]
        cos_lo = -(n_d @ lo_side) / np.maximum(n_lo, 1)
        cos_hi = (n_d @ hi_side) / np.maximum(n_hi, 1)
        facing = (n_lo > 0) & (n_hi > 0) & (cos_lo >= p.antipodal_cos) & (cos_hi >= p.antipodal_cos)
        in_region = np.where(facing, in_region, 0.0)
    return [
        _Chord(float(hi[k] - lo[k]), 0.5 * float(lo[k] + hi[k]), float(in_region[k]))
        if count[k] >= 4
        else None
        for k in range(len(offsets))
    ]


def _chord(
    ctx: SurfaceContext,
    region: int,
    c: FloatArray,
    d: FloatArray,
    z_lo: float,
    z_hi: float,
    p: GraspPoseParams,
) -> _Chord | None:
    """What the pads meet closing along horizontal ``d`` through ``c`` within [z_lo, z_hi]:
    the chord's width and centre, and the share of its end points in ``region`` (0 when its
    ends do not face the pads: a pad presses on faces that turn sideways, not on an edge's top
    face)."""
    strip = _strip(ctx, c, d, p.pad_half_width_m, p)
    return _strip_chords(strip, region, np.zeros(1), z_lo, z_hi, p)[0]


def _blocked(ctx: SurfaceContext, c: FloatArray, d: FloatArray, z_top: float) -> bool:
    """Whether the object rises above ``z_top`` where the descending hand would be."""
    rel = ctx.points - c
    perp = np.array([-d[1], d[0], 0.0])
    near = (np.abs(rel @ perp) <= 0.02) & (np.abs(rel @ d) <= 0.05)
    return bool(np.any(ctx.points[near, 2] > z_top))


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
    for a in np.linspace(0.0, np.pi, p.directions, endpoint=False):
        d = np.array([np.cos(a), np.sin(a), 0.0])
        perp = np.array([-d[1], d[0], 0.0])
        strip = _strip(ctx, c, d, p.offset_scan_m + p.pad_half_width_m + 1e-9, p)
        pick: tuple[_Chord, FloatArray, float] | None = None
        for z in z_scan[:12]:
            # slide the pads along the patch until both land on the region
            chords = _strip_chords(strip, region, offsets, z - p.reach(0.0), z + p.pad_up_m, p)
            for o, ch in zip(offsets, chords, strict=True):
                if (
                    ch is not None
                    and ch.width <= p.max_width_m
                    and ch.in_region >= p.min_contact_fraction
                ):
                    pick = (ch, c + perp * o, max(float(z), z_floor + p.reach(ch.width)))
                    break
            if pick is not None:
                break
        if pick is None:
            continue
        ch, c_o, z = pick
        if check_blocking and _blocked(ctx, c_o + d * ch.center, d, z + p.pad_up_m + 0.005):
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
