"""Algorithm 1's driver on fake stages, and the main job end to end in the simulator."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from graspaff.pipeline import Stages, run_algorithm1
from graspaff.select import BestConfig, BestRegion
from graspaff.types import (
    CameraFrame,
    ExecutionResult,
    GraspAffordance,
    GripperPose,
    Labels,
    NoResult,
    Region,
    Regions,
)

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
    def observe(self) -> CameraFrame:
        return FRAME

    def truth(self) -> dict[str, str]:
        return {"object": "mug"}


class KB:
    def fit(self, worlds: object, attributes: object, rng: object) -> None: ...

    def predict(self, labels: Labels) -> GraspAffordance:
        return GA

    def predict_batch(self, labels: list[Labels]) -> list[GraspAffordance]:
        return [GA for _ in labels]


def stages(**failing: NoResult) -> Stages:
    patches = Regions({1: Region(1, np.zeros((5, 3))), 2: Region(2, np.ones((5, 3)))})

    def pose(region: Region, frame: CameraFrame) -> GripperPose | NoResult:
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
    out = run_algorithm1(Env(), stages(), KB(), None, seen.append)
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
    assert run_algorithm1(Env(), stages(), KB()).as_dict()["oracle"] == []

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
        grasp_pose=lambda region, frame: GripperPose(np.zeros(3), np.eye(3)),
        send=lambda pose, env: ExecutionResult(True, "ok"),
    )
    assert run_algorithm1(Env(), oracle, KB()).as_dict()["oracle"] == ["labels", "segmentation"]


@pytest.mark.parametrize("stage", ["labels", "regions", "pose"])
def test_a_failed_stage_stops_the_run_and_is_recorded(stage: str) -> None:
    failure = NoResult(stage, "nothing_found", "because")
    out = run_algorithm1(Env(), stages(**{stage: failure}), KB())
    assert not out.success and out.failure == failure and out.result is None
    assert out.as_dict()["result"] == {
        "success": False,
        "reason": "nothing_found",
        "stage": stage,
        "detail": "because",
    }


def test_an_unknown_requested_affordance_is_a_failed_selection() -> None:
    out = run_algorithm1(Env(), stages(), KB(), "to_fly")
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
