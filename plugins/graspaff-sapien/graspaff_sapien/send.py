"""``sendToRobot``: ``send=sapien`` executes a grasp in SAPIEN, ``send=dry_run`` plans it.

Plan (shared): validate the pose (finite, a rotation, not wider than the gripper opens), then
tool waypoints ``hover`` (above the pre-grasp) -> ``pre_grasp`` (back
along the approach) -> ``grasp`` (a straight line, in steps) -> ``lift`` (straight up).  Each is
solved with the IK seeded from the previous one; any unreachable waypoint fails the plan.  The
arm's links are checked against the support along the joint-space path (a side grasp must not
sweep the forearm through the table).

Execute (``sapien``): PD joint drives tracking smooth joint-space interpolations, gravity
compensation every step, a force-limited drive on one finger joint with the others following
its measured angle.  Every loop is bounded by ``max_steps``; joint speeds beyond
``max_joint_velocity`` or non-finite state are reported ``unstable``.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from graspaff.data import write_atomic
from graspaff.types import ExecutionResult, FloatArray, GripperPose
from graspaff_sapien.robots import set_drive_targets


@dataclass
class SendConfig:
    """Shared by ``sapien`` and ``dry_run``."""

    lift_height_m: float = 0.12
    approach_steps: int = 3  # IK waypoints on the straight pre-grasp -> grasp line
    hover_height_m: float = 0.10  # side grasps pass over the pre-grasp from this high
    support_clearance_m: float = 0.025  # arm links stay this far above the support
    hand_clearance_m: float = 0.03  # tool point and fingertips too, outside the final approach
    elbow_clearance_m: float = 0.08  # IK solutions with the elbow lower than this are rejected
    max_joint_speed: float = 1.5  # rad/s (or m/s for the torso) of the interpolation
    min_segment_s: float = 0.25


@dataclass
class SapienSendConfig(SendConfig):
    """``send=sapien``: execute and measure."""

    close_time_s: float = 0.7
    hold_time_s: float = 0.5
    settle_time_s: float = 0.15
    max_steps: int = 6000  # hard bound on physics steps per grasp
    max_joint_velocity: float = 40.0  # rad/s; beyond is "unstable"
    success_lift_fraction: float = 0.6
    collision_impulse: float = 0.05  # N s over one step between arm and support = collision
    push_tolerance_m: float = 0.04  # object pushed this far before closing = collision
    require_region: bool = True  # success only if the pads hold the target region
    retreat: bool = True  # after a failed try, back out to rest (so a retry can follow)
    retreat_max_steps: int = 1500  # extra physics steps allowed for the retreat


@dataclass
class DryRunConfig(SendConfig):
    """``send=dry_run``: plan with IK, write the trajectory and poses as JSON."""

    output: str = "dry_run_trajectory.json"  # relative paths go under output_dir
    output_dir: str | None = None  # null: the run's folder (the current one outside a run)
    dt: float = 0.02


@dataclass
class Plan:
    names: list[str]  # joints of the trajectory (arm + torso)
    waypoints: list[tuple[str, dict[str, float], FloatArray]]  # (label, q, tool pose world)
    segments: list[tuple[str, np.ndarray, np.ndarray, float]] = field(default_factory=list)


def _fail(reason: str, t0: float, detail: str = "", **extra: Any) -> ExecutionResult:
    return ExecutionResult(
        False,
        reason,
        timings_s={"plan": time.perf_counter() - t0},
        extra={"detail": detail, "moved": False, **extra},
    )


#: segments that end at these waypoints are the final approach: the hand goes low by design
FINAL_APPROACH = ("approach", "grasp")


def _flipped(R: FloatArray) -> FloatArray:
    """The same grasp with the closing axis reversed (a symmetric parallel gripper)."""
    return np.asarray(R @ np.diag([1.0, -1.0, -1.0]), dtype=float)


def plan_grasp(pose: GripperPose, env: Any, cfg: SendConfig) -> Plan | ExecutionResult:
    """IK waypoints for ``pose`` in ``env``, or a failed :class:`ExecutionResult`.

    A parallel gripper reaches the same grasp with its closing axis either way round; both
    are planned and the one with the shorter joint-space path that passes the checks is kept
    (``extra.flipped`` in the result says which)."""
    t0 = time.perf_counter()
    pos = np.asarray(pose.position, dtype=float)
    R = np.asarray(pose.rotation, dtype=float)
    if (
        pos.shape != (3,)
        or R.shape != (3, 3)
        or not (np.all(np.isfinite(pos)) and np.all(np.isfinite(R)))
    ):
        return _fail("invalid_pose", t0, "non-finite or mis-shaped position/rotation")
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-3 or np.linalg.det(R) < 0.99:
        return _fail("invalid_pose", t0, "rotation is not orthonormal")
    if not np.isfinite(pose.pre_grasp_offset) or pose.pre_grasp_offset < 0:
        return _fail("invalid_pose", t0, "bad pre_grasp_offset")
    spec = env.world.spec
    if pose.width > spec.gripper.max_opening_m:
        return _fail(
            "invalid_pose",
            t0,
            f"object too wide for the gripper: {pose.width:.3f} m > "
            f"{spec.gripper.max_opening_m} m opening",
            too_wide=True,
        )
    best: Plan | ExecutionResult | None = None
    best_len = np.inf
    for rot in (R, _flipped(R)):
        plan = _plan_one(pos, rot, pose.pre_grasp_offset, env, cfg, t0)
        if isinstance(plan, ExecutionResult):
            if best is None:
                best = plan
            continue
        length = sum(float(np.abs(b - a).sum()) for _, a, b, _ in plan.segments)
        if length < best_len:
            best, best_len = plan, length
    assert best is not None
    return best


def _plan_one(
    pos: FloatArray, R: FloatArray, offset: float, env: Any, cfg: SendConfig, t0: float
) -> Plan | ExecutionResult:
    world = env.world
    spec = world.spec
    ik = env.scene_def._ik
    base = world.base_pose
    inv_base = np.linalg.inv(base)
    approach = R[:, 0]
    R_tool = R @ spec.grasp_to_tool

    def tool(p: FloatArray) -> FloatArray:
        T = np.eye(4)
        T[:3, :3] = R_tool
        T[:3, 3] = p
        return T

    pre = pos - approach * offset
    targets: list[tuple[str, FloatArray]] = []
    # every grasp passes over its pre-grasp, at least 0.2 m above the support (side grasps
    # hover_height_m above it): the joint-space move from rest then stays high and the hand
    # comes down onto the pre-grasp along a straight line
    side = approach[2] > -0.7
    hover_z = max(pre[2] + (cfg.hover_height_m if side else 0.0), world.support_top + 0.2)
    if hover_z > pre[2] + 0.02:
        targets.append(("hover", tool(np.array([pre[0], pre[1], hover_z]))))
    targets.append(("pre_grasp", tool(pre)))
    for k in range(1, cfg.approach_steps + 1):
        s = k / cfg.approach_steps
        targets.append(
            ("approach" if k < cfg.approach_steps else "grasp", tool(pre + s * (pos - pre)))
        )
    lift_top = pos + np.array([0, 0, cfg.lift_height_m])
    targets.append(("lift_mid", tool(0.5 * (pos + lift_top))))
    targets.append(("lift", tool(lift_top)))
    names = [*spec.arm_joints, *spec.extra_ik_joints]
    q_prev: dict[str, float] = {n: float(spec.rest.get(n, 0.0)) for n in names}
    start_q = dict(q_prev)
    waypoints: list[tuple[str, dict[str, float], FloatArray]] = [
        ("start", start_q, base @ ik.fk(spec, start_q))
    ]
    seed: dict[str, float] | None = None
    elbow = spec.elbow_link

    def elbow_up(q: dict[str, float]) -> bool:
        if elbow is None:
            return True
        p = (base @ ik.fk(spec, q, elbow))[:3, 3]
        return bool(p[2] >= world.support_top + cfg.elbow_clearance_m)

    for label, T in targets:
        res = ik.solve(spec, inv_base @ T, start=seed, accept=elbow_up)
        if not res.ok:
            what = "only elbow-down solutions" if res.reason == "rejected" else "IK failed"
            return _fail(
                "unreachable",
                t0,
                f"{what} at {label}: position error "
                f"{res.position_error_m:.3f} m, orientation {res.orientation_error_rad:.2f} rad",
                waypoint=label,
            )
        q = dict(res.q)
        # keep continuous joints on the branch nearest the previous waypoint
        for n in names:
            d = q[n] - q_prev[n]
            if abs(d) > np.pi and n.endswith("roll_joint"):
                q[n] -= 2 * np.pi * round(d / (2 * np.pi))
        waypoints.append((label, q, T))
        q_prev, seed = q, q
    plan = Plan(names, waypoints)
    # support clearance along the joint-space path: the arm always; the hand (tool point,
    # fingertips) too, except on the final approach, which goes low by design
    top = world.support_top
    lo, hi = world.support_box
    links = spec.arm_check_links
    tips = spec.tip_check_links
    for (la, qa, _), (lb, qb, _) in itertools.pairwise(waypoints):
        check = [(lk, cfg.support_clearance_m) for lk in links]
        if lb not in FINAL_APPROACH and not lb.startswith("lift"):
            check += [(lk, cfg.hand_clearance_m) for lk in tips]
        for s in np.linspace(0, 1, 8):
            q = {n: qa[n] + s * (qb[n] - qa[n]) for n in names}
            for link, clearance in check:
                p = (base @ ik.fk(spec, q, link))[:3, 3]
                inside = (
                    lo[0] - 0.05 <= p[0] <= hi[0] + 0.05 and lo[1] - 0.05 <= p[1] <= hi[1] + 0.05
                )
                if inside and p[2] < top + clearance:
                    return _fail(
                        "collision",
                        t0,
                        f"planned path takes {link} into the support "
                        f"between {la} and {lb} (z={p[2]:.3f})",
                        waypoint=lb,
                    )
    for (_, qa, _), (lb, qb, _) in itertools.pairwise(waypoints):
        a = np.array([qa[n] for n in names])
        b = np.array([qb[n] for n in names])
        dur = max(cfg.min_segment_s, float(np.abs(b - a).max()) / cfg.max_joint_speed)
        plan.segments.append((lb, a, b, dur))
    return plan


def _smooth(s: float) -> float:
    return s * s * (3 - 2 * s)


class SapienSend:
    """Execute the grasp in the episode's SAPIEN scene and measure what happened."""

    def __init__(self, config: SapienSendConfig) -> None:
        self.config = config

    def __call__(self, pose: GripperPose, env: Any) -> ExecutionResult:
        cfg = self.config
        t0 = time.perf_counter()
        plan = plan_grasp(pose, env, cfg)
        if isinstance(plan, ExecutionResult):
            return plan
        t_plan = time.perf_counter() - t0
        run = _Runner(env, plan, cfg, pose.region)
        t1 = time.perf_counter()
        result = run.execute()
        wall = time.perf_counter() - t1
        timings = {
            "plan": t_plan,
            "simulate": wall,
            "sim_time": run.steps * run.dt,
            **{f"phase_{k}": v for k, v in run.phase_times.items()},
        }
        extra = {
            **dict(result.extra),
            "steps": run.steps,
            "steps_per_s": run.steps / wall if wall > 0 else 0.0,
        }
        return ExecutionResult(
            result.success,
            result.reason,
            result.lift_height_m,
            result.contact_points,
            result.contact_region,
            timings,
            extra,
        )


class _Unstable(Exception):
    pass


class _StepBudget(Exception):
    pass


class _Runner:
    def __init__(
        self, env: Any, plan: Plan, cfg: SapienSendConfig, region: int | None = None
    ) -> None:
        self.env, self.plan, self.cfg = env, plan, cfg
        #: the region the pads must hold: the pose's own, else the episode's
        self.target_region = env.region if region is None else region
        world = env.world
        self.world = world
        self.robot = world.robot
        self.spec = world.spec
        self.dt = world.scene.get_timestep()
        self.joints = self.robot.get_active_joints()
        self.index = {j.get_name(): i for i, j in enumerate(self.joints)}
        self.q_target = np.array(self.robot.get_qpos(), dtype=float)
        g = self.spec.gripper
        self.driver = self.index[g.driver]
        self.followers = [(self.index[n], m) for n, m in g.followers.items()]
        self.grip_target = g.open
        gripper = {g.driver, *g.followers}
        self.vel_limit = np.array(
            [
                cfg.max_joint_velocity * (4.0 if j.get_name() in gripper else 1.0)
                for j in self.joints
            ]
        )
        self.steps = 0
        self.step_limit = cfg.max_steps
        self.phase_times: dict[str, float] = {}
        self.pad_names = set(g.pad_links)
        self.robot_link_names = {lk.get_name() for lk in self.robot.get_links()}
        self.support_ids = {e.per_scene_id for e in world.static_entities}
        self.target_id = env.target_id
        self.max_lift = 0.0

    # -- stepping -----------------------------------------------------------------------------
    def step(self, check_collision: bool = False) -> None:
        if self.steps >= self.step_limit:
            raise _StepBudget()
        qpos = np.asarray(self.robot.get_qpos(), dtype=float)
        q = self.q_target.copy()
        q[self.driver] = self.grip_target
        for i, m in self.followers:
            q[i] = m * qpos[self.driver]
        set_drive_targets(self.robot, q)
        self.env.step()
        self.steps += 1
        if self.steps % 5 == 0:
            qv = np.asarray(self.robot.get_qvel())
            qp = np.asarray(self.robot.get_qpos())
            obj = self.env.object_pose()
            speed = np.abs(qv) / self.vel_limit
            if (
                not np.all(np.isfinite(qv))
                or not np.all(np.isfinite(qp))
                or not np.all(np.isfinite(obj))
                or speed.max() > 1.0
            ):
                worst = int(np.nanargmax(speed))
                raise _Unstable(
                    f"joint speed {abs(qv[worst]):.1f} rad/s ({self.joints[worst].get_name()})"
                )
            rise = obj[2, 3] - self.env.settled_pose[2, 3]
            self.max_lift = max(self.max_lift, float(rise))
        if check_collision and self.steps % 2 == 0:
            hit = self._arm_support_contact()
            if hit:
                raise _Collision(hit)

    def _arm_support_contact(self) -> str:
        for c in self.world.scene.get_contacts():
            e0, e1 = c.bodies[0].entity, c.bodies[1].entity
            names = (e0.name, e1.name)
            ids = (e0.per_scene_id, e1.per_scene_id)
            for k in (0, 1):
                if names[k] in self.robot_link_names and ids[1 - k] in self.support_ids:
                    imp = sum(float(np.linalg.norm(p.impulse)) for p in c.points)
                    if imp > self.cfg.collision_impulse:
                        return f"{names[k]} hit the support ({names[1 - k]})"
        return ""

    def pad_contacts(self) -> tuple[np.ndarray, set[str]]:
        pts, pads = [], set()
        for c in self.world.scene.get_contacts():
            e0, e1 = c.bodies[0].entity, c.bodies[1].entity
            for k in (0, 1):
                a, b = (e0, e1) if k == 0 else (e1, e0)
                touching = any(np.linalg.norm(p.impulse) > 1e-6 for p in c.points)
                ours = a.name in self.robot_link_names and b.per_scene_id == self.target_id
                if touching and ours:
                    pts += [np.asarray(p.position, dtype=float) for p in c.points]
                    if a.name in self.pad_names:
                        pads.add(a.name)
        return (np.array(pts).reshape(-1, 3), pads)

    def move(self, a: np.ndarray, b: np.ndarray, duration: float, check: bool) -> None:
        idx = [self.index[n] for n in self.plan.names]
        n = max(1, round(duration / self.dt))
        for k in range(1, n + 1):
            s = _smooth(k / n)
            self.q_target[idx] = a + s * (b - a)
            self.step(check_collision=check)

    def wait(self, seconds: float, check: bool = False) -> None:
        for _ in range(max(1, round(seconds / self.dt))):
            self.step(check_collision=check)

    # -- the grasp ------------------------------------------------------------------------------
    def execute(self) -> ExecutionResult:
        result = self._execute()
        if not result.success and result.reason != "unstable" and self.cfg.retreat:
            with contextlib.suppress(_Unstable, _StepBudget):
                self.retreat()
        return result

    def retreat(self) -> None:
        """After a failed try: open, back out over the pre-grasp, return to rest and let the
        object settle, so that a planner can try again from the scene as it now is."""
        idx = [self.index[n] for n in self.plan.names]
        self.step_limit = self.steps + self.cfg.retreat_max_steps
        self.grip_target = self.spec.gripper.open
        self.wait(0.2)
        now = self.q_target[idx].copy()
        by_label = {
            lb: np.array([q[n] for n in self.plan.names]) for lb, q, _ in self.plan.waypoints
        }
        for label in ("pre_grasp", "hover", "start"):
            if label not in by_label:
                continue
            nxt = by_label[label]
            dur = max(
                self.cfg.min_segment_s,
                float(np.abs(nxt - now).max()) / self.cfg.max_joint_speed,
            )
            self.move(now, nxt, dur, check=False)
            now = nxt
        self.wait(0.3)
        self.env.settled_pose = self.env.object_pose()

    def _execute(self) -> ExecutionResult:
        cfg = self.cfg
        try:
            tp = time.perf_counter()
            self.grip_target = self.spec.gripper.open
            for label, a, b, dur in self.plan.segments:
                if label.startswith("lift"):
                    break
                self.move(a, b, dur, check=label not in FINAL_APPROACH)
            self.wait(cfg.settle_time_s)
            self.phase_times["approach"] = time.perf_counter() - tp
            moved = float(
                np.linalg.norm(self.env.object_pose()[:3, 3] - self.env.settled_pose[:3, 3])
            )
            if moved > cfg.push_tolerance_m:
                return self._result(False, "collision", f"the hand pushed the object {moved:.3f} m")
            tp = time.perf_counter()
            self.grip_target = self.spec.gripper.closed
            self.wait(cfg.close_time_s)
            self.phase_times["close"] = time.perf_counter() - tp
            _, pads = self.pad_contacts()
            if len(pads) < 2:
                return self._result(
                    False, "missed", f"pads touching the object after closing: {sorted(pads)}"
                )
            tp = time.perf_counter()
            for label, a, b, dur in self.plan.segments:
                if label.startswith("lift"):
                    self.move(a, b, dur * 1.5, check=False)
            self.wait(cfg.hold_time_s)
            self.phase_times["lift"] = time.perf_counter() - tp
        except _Unstable as exc:
            return self._result(False, "unstable", str(exc))
        except _StepBudget:
            return self._result(False, "unstable", f"step budget of {cfg.max_steps} exhausted")
        except _Collision as exc:
            return self._result(False, "collision", str(exc))
        rise = float(self.env.object_pose()[2, 3] - self.env.settled_pose[2, 3])
        _, pads = self.pad_contacts()
        if rise >= cfg.success_lift_fraction * cfg.lift_height_m and pads:
            res = self._result(True, "ok")
            if cfg.require_region and res.contact_region != self.target_region:
                return replace(
                    res,
                    success=False,
                    reason="wrong_region",
                    extra={
                        **dict(res.extra),
                        "detail": f"held by region {res.contact_region}, "
                        f"not the target region {self.target_region}",
                    },
                )
            return res
        if self.max_lift >= 0.02:
            return self._result(False, "slipped", f"lifted to {self.max_lift:.3f} m, then lost")
        return self._result(False, "missed", f"object rose {rise:.3f} m")

    def _result(self, success: bool, reason: str, detail: str = "") -> ExecutionResult:
        pts, pads = self.pad_contacts()
        region = None
        if len(pts):
            T = self.env.object_pose()
            local = (pts - T[:3, 3]) @ T[:3, :3]
            regions = self.env.model.region_of_points(local)
            vals, counts = np.unique(regions, return_counts=True)
            region = int(vals[np.argmax(counts)])
        rise = float(self.env.object_pose()[2, 3] - self.env.settled_pose[2, 3])
        return ExecutionResult(
            success,
            reason,
            max(rise, 0.0),
            pts,
            region,
            extra={"detail": detail, "pads_in_contact": sorted(pads), "max_lift_m": self.max_lift},
        )


class _Collision(Exception):
    pass


class DryRunSend:
    """Plan only: write the joint trajectory and the waypoint poses as JSON."""

    def __init__(self, config: DryRunConfig) -> None:
        self.config = config

    def __call__(self, pose: GripperPose, env: Any) -> ExecutionResult:
        cfg = self.config
        t0 = time.perf_counter()
        plan = plan_grasp(pose, env, cfg)
        if isinstance(plan, ExecutionResult):
            return plan
        traj: list[dict[str, Any]] = []
        t = 0.0
        for label, a, b, dur in plan.segments:
            n = max(1, round(dur / cfg.dt))
            for k in range(1, n + 1):
                s = _smooth(k / n)
                traj.append(
                    {
                        "t": round(t + k * dur / n, 6),
                        "segment": label,
                        "q": [float(v) for v in a + s * (b - a)],
                    }
                )
            t += dur
        doc = {
            "robot": env.world.spec.name,
            "joints": plan.names,
            "grasp_pose": pose.as_dict(),
            "waypoints": [
                {"label": lb, "q": q, "tool_pose": np.asarray(T).tolist()}
                for lb, q, T in plan.waypoints
            ],
            "trajectory": traj,
            "duration_s": t,
        }
        out = Path(cfg.output)
        if not out.is_absolute():
            out = Path(cfg.output_dir or ".") / out
        write_atomic(out, json.dumps(doc, indent=1))
        return ExecutionResult(
            True,
            "ok",
            0.0,
            timings_s={"plan": time.perf_counter() - t0},
            extra={"dry_run": True, "trajectory_file": str(out), "duration_s": t},
        )


def make_sapien_send(config: SapienSendConfig) -> SapienSend:
    return SapienSend(config)


def make_dry_run(config: DryRunConfig) -> DryRunSend:
    return DryRunSend(config)
