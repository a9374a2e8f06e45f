"""``ik=placo``: inverse kinematics of the robot's arm with placo.

The solver moves only the arm joints (and the PR2 torso when ``robot.use_torso``), with joint
limits on, from an "elbow out" seed (or a given start configuration).  A target it cannot reach
within ``position_tol_m`` / ``orientation_tol_rad`` is reported as ``unreachable``: the
configuration is never returned when the residual is too large.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from graspaff.types import FloatArray
from graspaff_sapien.robots import RobotSpec, load_placo_robot


@dataclass
class PlacoIKConfig:
    """``ik=placo``."""

    iterations: int = 200
    position_tol_m: float = 0.004
    orientation_tol_rad: float = 0.03
    posture_weight: float = 1e-4
    restarts: int = 8  # extra tries from perturbed seeds when the first fails


@dataclass(frozen=True)
class IKResult:
    ok: bool
    q: dict[str, float]  # arm (+ torso) joints
    position_error_m: float
    orientation_error_rad: float
    reason: str = "ok"


def _rotation_angle(R: FloatArray) -> float:
    return float(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)))


class PlacoIK:
    """Arm IK for one robot (built lazily per :class:`RobotSpec`)."""

    def __init__(self, config: PlacoIKConfig) -> None:
        self.config = config
        self._robots: dict[str, tuple[Any, Any, Any, Any, RobotSpec]] = {}

    def _setup(self, spec: RobotSpec) -> tuple[Any, Any, Any, Any, RobotSpec]:
        if spec.name in self._robots:
            return self._robots[spec.name]
        import placo

        robot = load_placo_robot(spec)
        solver = placo.KinematicsSolver(robot)
        solver.mask_fbase(True)
        moving = set(spec.arm_joints) | set(spec.extra_ik_joints)
        for name in robot.joint_names():
            if name not in moving:
                solver.mask_dof(name)
        solver.enable_joint_limits(True)
        solver.enable_velocity_limits(False)
        frame = solver.add_frame_task(spec.tool_frame, np.eye(4))
        frame.configure("tool", "soft", 1.0, 1.0)
        posture = solver.add_joints_task()
        posture.set_joints({n: float(v) for n, v in spec.ik_seed.items()})
        posture.configure("posture", "soft", self.config.posture_weight)
        entry = (placo, robot, solver, frame, spec)
        self._robots[spec.name] = entry
        return entry

    def fk(self, spec: RobotSpec, q: Mapping[str, float], frame: str | None = None) -> FloatArray:
        """Pose of ``frame`` (default the tool frame) in the robot base frame."""
        _, robot, _, _, _ = self._setup(spec)
        for name, value in {**spec.rest, **q}.items():
            if name in robot.joint_names():
                robot.set_joint(name, float(value))
        robot.update_kinematics()
        return np.array(robot.get_T_world_frame(frame or spec.tool_frame))

    def solve(
        self,
        spec: RobotSpec,
        target_in_base: FloatArray,
        start: Mapping[str, float] | None = None,
        accept: Callable[[dict[str, float]], bool] | None = None,
    ) -> IKResult:
        """Joint values reaching ``target_in_base`` (4x4 tool pose in the base frame)."""
        T = np.asarray(target_in_base, dtype=float)
        moving = (*spec.arm_joints, *spec.extra_ik_joints)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            return IKResult(False, {}, float("inf"), float("inf"), "invalid_pose")
        _, robot, solver, frame, _ = self._setup(spec)
        rng = np.random.default_rng(0)  # deterministic restarts
        best: IKResult | None = None
        seed0 = {**spec.rest, **spec.ik_seed, **(start or {})}
        for attempt in range(1 + self.config.restarts):
            seed = dict(seed0)
            if attempt == 1 and start:  # the canonical elbow-out seed
                seed = {**spec.rest, **spec.ik_seed}
            elif attempt > 0:
                for name in spec.arm_joints:
                    seed[name] = spec.ik_seed.get(name, 0.0) + float(rng.normal(0.0, 0.9))
            for name, value in {**spec.rest, **seed}.items():
                if name in robot.joint_names():
                    robot.set_joint(name, float(value))
            for name in spec.arm_joints:  # clamp the seed into the limits
                lo, hi = robot.get_joint_limits(name)
                if np.isfinite(lo) and np.isfinite(hi):
                    robot.set_joint(
                        name, float(np.clip(robot.get_joint(name), lo + 1e-3, hi - 1e-3))
                    )
            robot.update_kinematics()
            frame.T_world_frame = T
            for it in range(self.config.iterations):
                solver.solve(True)
                robot.update_kinematics()
                if it % 10 == 9:
                    T_now = np.array(robot.get_T_world_frame(spec.tool_frame))
                    pos_err = float(np.linalg.norm(T_now[:3, 3] - T[:3, 3]))
                    rot_err = _rotation_angle(T_now[:3, :3].T @ T[:3, :3])
                    if (
                        pos_err < 0.2 * self.config.position_tol_m
                        and rot_err < 0.2 * self.config.orientation_tol_rad
                    ):
                        break
            T_now = np.array(robot.get_T_world_frame(spec.tool_frame))
            pos_err = float(np.linalg.norm(T_now[:3, 3] - T[:3, 3]))
            rot_err = _rotation_angle(T_now[:3, :3].T @ T[:3, :3])
            q = {name: float(robot.get_joint(name)) for name in moving}
            ok = (
                pos_err <= self.config.position_tol_m and rot_err <= self.config.orientation_tol_rad
            )
            result = IKResult(ok, q, pos_err, rot_err, "ok" if ok else "unreachable")
            if ok and (accept is None or accept(q)):
                return result
            if ok:  # reached, but the caller rejects the configuration (e.g. elbow down)
                result = IKResult(False, q, pos_err + 1.0, rot_err, "rejected")
            if (
                best is None
                or pos_err + 0.1 * rot_err
                < best.position_error_m + 0.1 * best.orientation_error_rad
            ):
                best = result
        assert best is not None
        reason = "rejected" if best.reason == "rejected" else "unreachable"
        err = best.position_error_m - (1.0 if reason == "rejected" else 0.0)
        return IKResult(False, {}, err, best.orientation_error_rad, reason)


def make_placo_ik(config: PlacoIKConfig) -> PlacoIK:
    return PlacoIK(config)
