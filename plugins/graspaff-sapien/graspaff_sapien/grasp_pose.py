"""A simple grasp pose from a region's points (dominant plane / PCA), for ground-truth runs.

This is the helper the ``grasp_episode`` task and the benchmark use with the ground-truth patch;
the perception ``extractGraspPose`` plugin replaces it in the full pipeline.  Conventions follow
:class:`graspaff.types.GripperPose`: rotation columns are the approach (x), the closing axis (y)
and z = x x y.

* Ring-like patches (a rim: the centroid lies far from every point) get a top pinch on the wall
  at the point nearest the robot, closing radially.
* Otherwise the patch's horizontal principal axes give its narrow width.  A tall patch standing
  well above the support is grasped from the side (approach from the robot, tilted down a
  little so the forearm stays above the support), closing horizontally across it; a low or
  flat patch from the top, closing across its narrow horizontal axis.
* A patch wider than the gripper opening in every candidate direction gives
  ``NoResult("extract_grasp_pose", "too_wide")``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspaff.types import FloatArray, GripperPose, NoResult


@dataclass(frozen=True)
class GraspPoseParams:
    max_width_m: float = 0.085  # widest patch the gripper closes on (PR2 opening 0.09 m)
    finger_clearance_m: float = 0.014  # tool point height above the support, at least
    side_min_height_m: float = 0.05  # patches this tall (and high enough) get side grasps
    side_min_elevation_m: float = 0.025  # patch centroid above the support for a side grasp
    side_tilt_rad: float = 0.26  # approach tilted down by this much on side grasps
    pre_grasp_offset_m: float = 0.10
    rim_depth_m: float = 0.012  # how far below a rim's top the pads close
    thin_width_m: float = 0.03  # features this narrow (and not taller than below) get top pinches
    thin_max_height_m: float = 0.09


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


def _side(
    c: FloatArray, side_dir: FloatArray, side_close: FloatArray, width: float, p: GraspPoseParams
) -> GripperPose:
    t = p.side_tilt_rad
    approach = side_dir * np.cos(t) + np.array([0.0, 0.0, -np.sin(t)])
    return GripperPose(c.copy(), _frame(approach, side_close), p.pre_grasp_offset_m, width)


def grasp_pose_from_points(
    points: FloatArray,
    support_z: float,
    robot_xy: FloatArray,
    params: GraspPoseParams | None = None,
) -> GripperPose | NoResult:
    """A gripper pose (world) for the patch ``points`` (N x 3, world)."""
    p = params or GraspPoseParams()
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[0] < 5 or not np.all(np.isfinite(pts)):
        return NoResult("extract_grasp_pose", "empty_region", f"{len(pts)} points")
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
    if side_ok and hz >= p.side_min_height_m and not thin:
        return _side(c, side_dir, side_close, w_side, p)
    if radial.min() > 0.015 and radial.mean() > 0.02:  # a ring: pinch its wall
        top = pts[pts[:, 2] >= zmax - 0.01]
        near = top[np.argmin((top[:, :2] - c[:2]) @ to_obj)]
        r_dir = np.append(near[:2] - c[:2], 0.0)
        r_dir /= np.linalg.norm(r_dir)
        pos = np.array(
            [near[0], near[1], max(zmax - p.rim_depth_m, support_z + p.finger_clearance_m)]
        )
        rot = _frame(np.array([0.0, 0.0, -1.0]), r_dir)
        return GripperPose(pos, rot, p.pre_grasp_offset_m, 0.01)
    e_short, w_short = _narrowest(horiz)
    top_ok = w_short <= p.max_width_m
    if side_ok and not top_ok:
        return _side(c, side_dir, side_close, w_side, p)
    if top_ok:
        if e_short @ np.array([-to_obj[1], to_obj[0], 0.0]) < 0:  # a consistent sign
            e_short = -e_short
        z = max(min(float(c[2]), zmax - 0.01), support_z + p.finger_clearance_m)
        rot = _frame(np.array([0.0, 0.0, -1.0]), e_short)
        return GripperPose(np.array([c[0], c[1], z]), rot, p.pre_grasp_offset_m, w_short)
    return NoResult(
        "extract_grasp_pose",
        "too_wide",
        f"patch {min(w_short, w_side):.3f} m > {p.max_width_m} m opening",
    )
