"""Algorithm 1's driver on fake stages, and the main job end to end in the simulator."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from graspaff.pipeline import Stages, run_algorithm1
from graspaff.select import BestConfig, BestRegion
from graspaff.types import (
    CameraFrame,
    ExecutionResult,
    GraspAffordance,
    GraspScene,
    Gripper,
    GripperPose,
    Labels,
    NoResult,
    Region,
    Regions,
    Truth,
)


def run_strict(*args: Any, **kwargs: Any) -> Any:
    """Algorithm 1 with stage exceptions raised (a test of the driver must see them)."""
    return run_algorithm1(*args, strict=True, **kwargs)


FRAME = CameraFrame(
    np.zeros((8, 8, 3), np.uint8),
    np.ones((8, 8)),
    np.ones((8, 8), np.int32),
    np.eye(3),
    np.eye(4),
    target_id=1,
)
GA = GraspAffordance(
    ("to_pour", "to_cut"), (1, 2), np.array([[0.1, 0.6], [0.2, 0.1]]), np.array([0.7, 0.3])
)


class Env:
    def __init__(self) -> None:
        self.observed = 0

    def observe(self) -> CameraFrame:
        self.observed += 1
        return FRAME

    def truth(self) -> Truth:
        return Truth(object="mug")

    def gripper(self) -> Gripper:
        return Gripper(max_opening_m=0.09, tip_reach_m=0.02)


class KB:
    def fit(self, worlds: object, attributes: object, rng: object) -> None: ...

    def predict(self, labels: Labels) -> GraspAffordance:
        return GA

    def predict_batch(self, labels: list[Labels]) -> list[GraspAffordance]:
        return [GA for _ in labels]


def stages(**failing: NoResult) -> Stages:
    patches = Regions({1: Region(1, np.zeros((5, 3))), 2: Region(2, np.ones((5, 3)))})

    def pose(region: Region, frame: CameraFrame, scene: GraspScene) -> GripperPose | NoResult:
        return failing.get("pose") or GripperPose(region.points.mean(axis=0), np.eye(3))

    return Stages(
        perception=lambda frame: failing.get("labels") or Labels.certain({"shape": "cylinder"}),
        regions=lambda frame: failing.get("regions") or patches,
        select=BestRegion(BestConfig()),
        grasp_pose=pose,
        send=lambda pose, env: ExecutionResult(True, "ok", lift_height_m=0.1, contact_region=2),
    )


def test_every_stage_runs_in_order_and_is_timed() -> None:
    seen: list[str] = []
    out = run_strict(Env(), stages(), KB(), None, seen.append)
    assert seen == [
        "observe",
        "imageToLabels",
        "regionsFromCloud",
        "semanticRelation",
        "selectGrasp",
        "extractGraspPose",
        "sendToRobot",
    ]
    assert out.success and out.selection is not None and out.selection.region == 2
    assert out.pose is not None and np.allclose(out.pose.position, 1.0)
    record = out.as_dict()
    assert record["selected"]["affordance"] == "to_pour" and record["result"]["success"]
    assert record["ga_r"][0] == ["to_pour", 2, 0.6]
    assert set(record["timings_s"]) == set(seen)


def test_the_record_names_the_simulator_truth_the_stages_read() -> None:
    assert run_strict(Env(), stages(), KB()).as_dict()["oracle"] == []

    class MaskedRegions:
        simulator_truth = ("segmentation",)

        def __call__(self, frame: CameraFrame) -> Regions:
            return Regions({2: Region(2, np.ones((5, 3)))})

    class TrueLabels:
        simulator_truth = ("labels", "segmentation")

        def __call__(self, frame: CameraFrame) -> Labels:
            return Labels.certain({"shape": "cylinder"})

    oracle = Stages(
        perception=TrueLabels(),
        regions=MaskedRegions(),
        select=BestRegion(BestConfig()),
        grasp_pose=lambda region, frame, scene: GripperPose(np.zeros(3), np.eye(3)),
        send=lambda pose, env: ExecutionResult(True, "ok"),
    )
    assert run_strict(Env(), oracle, KB()).as_dict()["oracle"] == ["labels", "segmentation"]


@pytest.mark.parametrize("stage", ["labels", "regions", "pose"])
def test_a_failed_stage_stops_the_run_and_is_recorded(stage: str) -> None:
    failure = NoResult(stage, "nothing_found", "because")
    out = run_strict(Env(), stages(**{stage: failure}), KB())
    assert not out.success and out.failure == failure and out.result is None
    assert out.as_dict()["result"] == {
        "success": False,
        "reason": "nothing_found",
        "stage": stage,
        "detail": "because",
    }


def test_an_unknown_requested_affordance_is_a_failed_selection() -> None:
    out = run_strict(Env(), stages(), KB(), "to_fly")
    assert out.failure is not None and out.failure.reason == "unknown_affordance"


@pytest.mark.slow
@pytest.mark.sim
@pytest.mark.skipif(importlib.util.find_spec("graspaff_sapien") is None, reason="no simulator")
def test_main_job_runs_algorithm1_in_the_office(tmp_path: Path) -> None:
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "graspaff",
            "+reasoner=mln",
            "+scene=office",
            f"hydra.run.dir={tmp_path}",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    run = json.loads((tmp_path / "run.json").read_text())
    assert run["scene"] == "office" and run["kb"]["reasoner"] == "mln"
    assert set(run["labels"]) == {"shape", "material", "texture", "category", "location"}
    assert run["ga_r"] and run["result"]["reason"]
    assert (tmp_path / "scene.png").stat().st_size > 10_000
    assert "outcome:" in done.stdout


def _turned(position: float, degrees: float) -> GripperPose:
    a = np.deg2rad(degrees)
    rot = np.array([[0.0, -np.sin(a), np.cos(a)], [0.0, np.cos(a), np.sin(a)], [-1.0, 0.0, 0.0]])
    return GripperPose(np.full(3, position), rot)


class Sender:
    """Fails the first ``failures`` tries with ``reason``, then holds the pose's region."""

    def __init__(self, failures: int, reason: str = "missed") -> None:
        self.failures, self.reason = failures, reason
        self.sent: list[GripperPose] = []

    def __call__(self, pose: GripperPose, env: object) -> ExecutionResult:
        self.sent.append(pose)
        if len(self.sent) <= self.failures:
            return ExecutionResult(False, self.reason)
        return ExecutionResult(True, "ok", lift_height_m=0.1, contact_region=pose.region)


def retry_stages(send: Sender, poses: dict[int, list[GripperPose] | NoResult]) -> Stages:
    patches = Regions({1: Region(1, np.zeros((5, 3))), 2: Region(2, np.ones((5, 3)))})
    return Stages(
        perception=lambda frame: Labels.certain({"shape": "cylinder"}),
        regions=lambda frame: patches,
        select=BestRegion(BestConfig()),
        grasp_pose=lambda region, frame, scene: poses[region.label],
        send=send,
    )


def test_a_failed_try_sends_the_next_ranked_pose_after_looking_again() -> None:
    ranked = [_turned(1.0, 0.0), _turned(1.0, 5.0), _turned(1.0, 60.0)]
    send, env = Sender(failures=1), Env()
    out = run_strict(env, retry_stages(send, {2: ranked}), KB())
    # the second pose is the first one again (5 degrees off): the third is sent
    assert [p.rotation[1, 1] for p in send.sent] == [
        ranked[0].rotation[1, 1],
        ranked[2].rotation[1, 1],
    ]
    assert out.success and env.observed == 2
    assert [t["reason"] for t in out.tries] == ["missed", "ok"]
    assert out.as_dict()["tries"][1] == {"region": 2, "stage": "sendToRobot", "reason": "ok"}


def test_tries_stop_at_the_limit_and_at_a_final_failure() -> None:
    from graspaff.config import TriesConfig

    ranked = [_turned(1.0, a) for a in (0.0, 45.0, 90.0, 135.0)]
    send = Sender(failures=9)
    out = run_strict(Env(), retry_stages(send, {2: ranked}), KB(), tries=TriesConfig(max=2))
    assert len(send.sent) == 2 and not out.success
    unstable = Sender(failures=9, reason="unstable")
    run_strict(Env(), retry_stages(unstable, {2: ranked}), KB())
    assert len(unstable.sent) == 1


def test_a_region_without_a_pose_hands_over_to_the_tasks_next_region() -> None:
    send = Sender(failures=0)
    none = NoResult("extractGraspPose", "too_wide", "12 cm")
    out = run_strict(Env(), retry_stages(send, {2: none, 1: [_turned(0.0, 0.0)]}), KB())
    # to_pour is detected (0.7); its best region 2 has no grasp, so region 1 is held
    assert out.success and out.selection is not None
    assert (out.selection.affordance, out.selection.region) == ("to_pour", 1)
    assert out.tries[0] == {"region": 2, "stage": "extractGraspPose", "reason": "too_wide"}
    assert out.failure is None


def test_without_next_region_the_pose_failure_is_the_outcome() -> None:
    from graspaff.config import TriesConfig

    none = NoResult("extractGraspPose", "too_wide", "12 cm")
    out = run_algorithm1(
        Env(),
        retry_stages(Sender(0), {2: none, 1: [_turned(0.0, 0.0)]}),
        KB(),
        tries=TriesConfig(next_region=False),
    )
    assert not out.success and out.failure == none and out.result is None


def test_a_stage_that_raises_fails_its_run_unless_strict() -> None:
    def broken(frame: CameraFrame) -> Regions:
        raise ValueError("bad depth")

    raising = Stages(
        perception=lambda frame: Labels.certain({"shape": "cylinder"}),
        regions=broken,
        select=BestRegion(BestConfig()),
        grasp_pose=lambda region, frame, scene: GripperPose(np.zeros(3), np.eye(3)),
        send=lambda pose, env: ExecutionResult(True, "ok"),
    )
    out = run_algorithm1(Env(), raising, KB())
    assert out.failure == NoResult("regionsFromCloud", "internal error", "ValueError: bad depth")
    with pytest.raises(ValueError, match="bad depth"):
        run_algorithm1(Env(), raising, KB(), strict=True)


def test_a_region_not_found_again_is_recorded_and_the_next_region_tried() -> None:
    first = Regions({1: Region(1, np.zeros((5, 3))), 2: Region(2, np.ones((5, 3)))})
    later = Regions({1: Region(1, np.zeros((5, 3)))})
    seen = iter([first, later, later])
    stages = Stages(
        perception=lambda frame: Labels.certain({"shape": "cylinder"}),
        regions=lambda frame: next(seen),
        select=BestRegion(BestConfig()),
        grasp_pose=lambda region, frame, scene: [_turned(float(region.label), 0.0)],
        send=Sender(failures=1),
    )
    out = run_strict(Env(), stages, KB())
    assert [(t["region"], t["reason"]) for t in out.tries] == [
        (2, "missed"),
        (2, "region lost"),
        (1, "ok"),
    ]
    assert out.success and out.selection is not None and out.selection.region == 1


def test_a_config_without_a_send_stage_is_refused_naming_the_choices(tmp_path: Path) -> None:
    from omegaconf import OmegaConf

    from graspaff.pipeline import send_node
    from graspaff.plugins import load_registries
    from graspaff.registry import ConfigError

    registries = load_registries()
    with pytest.raises(
        ConfigError, match=r"no send implementation selected .*available: .*dry_run"
    ):
        send_node(OmegaConf.create({"send": None}), tmp_path, registries)
    node = send_node(OmegaConf.create({"send": {"name": "dry_run"}}), tmp_path, registries)
    assert node["name"] == "dry_run"
