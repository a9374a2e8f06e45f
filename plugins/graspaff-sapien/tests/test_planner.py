"""``grasp_pose=simulator`` says which truth it lacks."""

from __future__ import annotations

import numpy as np
from graspaff_sapien.planner import SimulatorPlanner, SimulatorPlannerConfig

from graspaff.grasping import SurfaceContext
from graspaff.types import CameraFrame, GraspScene, Gripper, NoResult, Region, Regions, Truth


def frame(truth: Truth | None) -> CameraFrame:
    return CameraFrame(
        np.zeros((8, 8, 3), np.uint8),
        np.ones((8, 8)),
        np.ones((8, 8), np.int32),
        np.eye(3),
        np.eye(4),
        target_id=1,
        truth=truth,
    )


def test_the_simulator_planner_needs_the_surface_and_the_support_height() -> None:
    region = Region(1, np.zeros((5, 3)))
    scene = GraspScene(Regions({1: region}), Gripper(max_opening_m=0.09, tip_reach_m=0.02))
    planner = SimulatorPlanner(SimulatorPlannerConfig())
    surface = SurfaceContext(np.zeros((5, 3)), np.ones(5, np.int64))
    for truth in (None, Truth(object="mug", support_z=0.7), Truth(surface=surface)):
        got = planner(region, frame(truth), scene)
        assert isinstance(got, NoResult) and got.reason == "no ground truth"
        assert "truth.surface" in got.detail
