"""``grasp_pose=simulator``: the simulator's grasp planner on the object's true surface.

An oracle for measuring where grasps are lost: the frame's truth carries the object's labelled
mesh samples (``Truth.surface``, a :class:`graspaff.grasping.SurfaceContext`) and the support
height (``Truth.support_z``), and :func:`graspaff.grasping.grasp_candidates` plans on the true
region's samples and that surface, as :func:`graspaff_sapien.trials.grasp_region` does.  The
region's label comes from the chosen patch; nothing else of the patch is used.  Runs record it
under ``oracle`` as ``surface``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspaff.grasping import GraspPoseParams, grasp_candidates
from graspaff.types import CameraFrame, GraspScene, GripperPose, NoResult, Region

STAGE = "extractGraspPose"


@dataclass
class SimulatorPlannerConfig:
    """``grasp_pose=simulator`` (no settings: the planner uses the robot's gripper)."""


class SimulatorPlanner:
    simulator_truth = ("surface",)

    def __init__(self, config: SimulatorPlannerConfig) -> None:
        self.config = config

    def __call__(
        self, region: Region, frame: CameraFrame, scene: GraspScene
    ) -> list[GripperPose] | NoResult:
        truth = frame.truth
        if truth is None or truth.surface is None or truth.support_z is None:
            return NoResult(
                STAGE, "no ground truth", "the frame carries no truth.surface and truth.support_z"
            )
        surface = truth.surface
        patch = surface.points[np.asarray(surface.labels) == region.label]
        params = GraspPoseParams.for_gripper(scene.gripper)
        origin = np.asarray(scene.gripper.approach_xy, dtype=float)
        found = grasp_candidates(patch, truth.support_z, origin, params, surface, region.label)
        return found if isinstance(found, NoResult) else list(found)
