"""Grasping a ground-truth region with retries over alternative grasps (task and benchmark).

:func:`grasp_region` computes the candidate grasps of the region from the ground-truth patch
and the object's labelled surface (:func:`graspaff.grasping.grasp_candidates`) and
sends the best one.  When a try fails for a reason a planner can act on (unreachable, a
predicted or real collision, a miss, a slip, the wrong region held), the arm has backed out to
rest (``SapienSendConfig.retreat``) and the candidates are recomputed from the object's pose as
it now is; the next one not tried yet is sent, up to ``max_attempts`` tries.  Every try is
reported in ``extra["attempts"]``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from graspaff.grasping import GraspPoseParams, grasp_candidates
from graspaff.pipeline import FINAL_REASONS, same_grasp
from graspaff.types import ExecutionResult, FloatArray, GripperPose, NoResult


def robot_xy(env: Any) -> FloatArray:
    """Where grasps are approached from (the robot spec's shoulder)."""
    return np.asarray(env.gripper().approach_xy, dtype=float)


def grasp_region(
    env: Any,
    region: int,
    send: Any,
    max_attempts: int = 3,
    params: GraspPoseParams | None = None,
) -> tuple[ExecutionResult, GripperPose | NoResult]:
    """Grasp ``region`` of the episode's object; returns the last result and its pose."""
    params = params or GraspPoseParams.for_gripper(env.gripper())
    tried: list[GripperPose] = []
    attempts: list[dict[str, Any]] = []
    result: ExecutionResult | None = None
    pose: GripperPose | NoResult = NoResult("extractGraspPose", "empty_region")
    steps = 0
    sim = 0.0
    for _ in range(max(1, max_attempts)):
        cands = grasp_candidates(
            env.region_points_world(region),
            env.world.support_top,
            robot_xy(env),
            params,
            env.surface_context(),
            region,
        )
        if isinstance(cands, NoResult):
            if result is None:
                pose = cands
                result = ExecutionResult(
                    False, "invalid_pose", extra={"detail": str(cands), "attempts": []}
                )
            break
        fresh = [c for c in cands if not any(same_grasp(c, t) for t in tried)]
        if not fresh:
            break
        pose = fresh[0]
        tried.append(pose)
        result = send(pose, env)
        steps += int(result.extra.get("steps", 0))
        sim += float(result.timings_s.get("simulate", 0.0))
        attempts.append(
            {
                "reason": result.reason,
                "contact_region": result.contact_region,
                "approach": [round(float(v), 3) for v in pose.approach],
                "closing": [round(float(v), 3) for v in pose.rotation[:, 1]],
                "detail": str(result.extra.get("detail", "")),
            }
        )
        if result.success or result.reason in FINAL_REASONS:
            break
    assert result is not None
    extra = {**dict(result.extra), "attempts": attempts, "steps": steps}
    timings = {**dict(result.timings_s), "simulate_all": sim}
    return (
        ExecutionResult(
            result.success,
            result.reason,
            result.lift_height_m,
            result.contact_points,
            result.contact_region,
            timings,
            extra,
        ),
        pose,
    )
