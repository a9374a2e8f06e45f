"""task=robot_trials: the plan, Table II aggregation, per-trial files and resume, failures, and
small real runs in the simulator (locally, and as submitit shards)."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from omegaconf import DictConfig, OmegaConf

import graspaff.builtin
from graspaff.catalogue import load_catalogue
from graspaff.config import GraspaffConfig
from graspaff.hookspecs import Register, hookimpl
from graspaff.metrics import mesh_region_points
from graspaff.plugins import get_plugin_manager, load_registries
from graspaff.registry import ConfigError, Registries, RunContext
from graspaff.sweep import combine_trials, write_combined_trials
from graspaff.tasks.robot_trials import RobotTrialsTask
from graspaff.trials.aggregate import aggregate, summarise, trials_csv
from graspaff.trials.plan import plan_trials, shard
from graspaff.types import (
    CameraFrame,
    ExecutionResult,
    Gripper,
    GripperPose,
    Labels,
    NoResult,
    ObjectMesh,
    Region,
    Regions,
    Truth,
)

HAS_SIM = importlib.util.find_spec("graspaff_sapien") is not None

# -- the plan -------------------------------------------------------------------------------


def test_the_full_plan_is_16_classes_by_25_trials_in_known_scenes() -> None:
    cat = load_catalogue()
    specs = plan_trials(cat, 25)
    assert len(specs) == 400 and len({s.id for s in specs}) == 400
    assert len({s.seed for s in specs}) == 400
    assert {s.object_class for s in specs} == {c.name for c in cat.robot_test_classes()}
    for s in specs:  # every trial's scene is one where the catalogue says the class is found
        assert cat[s.object_class].affordances_at(
            {"dining_room": "diningroom", "living_room": "livingroom"}.get(s.scene, s.scene)
        )
    mug = [s.scene for s in specs if s.object_class == "mug"]
    assert set(mug) == {"kitchen", "dining_room", "office"}
    assert {s.scene for s in specs if s.object_class == "remote"} <= {"living_room", "bedroom"}
    assert plan_trials(cat, 2, classes=["mug"])[1].seed == specs[1].seed  # subset-independent
    parts = [shard(specs, i, 3) for i in range(3)]
    assert sorted(s.id for p in parts for s in p) == sorted(s.id for s in specs)
    with pytest.raises(ConfigError):
        plan_trials(cat, 1, classes=["hammer_of_thor"])
    with pytest.raises(ConfigError):
        shard(specs, 3, 3)


# -- aggregation ----------------------------------------------------------------------------


def rec(ctx: str, det: bool, d_h: float, grasp: bool | None, cls: str = "x", **kw: Any) -> dict:
    return {
        "id": f"{cls}-{len(kw)}-{det}-{d_h}-{grasp}",
        "class": cls,
        "shape_context": ctx,
        "scene": "kitchen",
        "seed": 0,
        "detection": det,
        "d_h": d_h,
        "grasp": grasp,
        **kw,
    }


def test_aggregation_matches_hand_computed_numbers() -> None:
    records = [
        rec("cubic", True, 0.1, True, "book"),
        rec("cubic", True, 0.3, False, "box", failure={"stage": "sendToRobot", "reason": "slip"}),
        rec("cubic", False, 0.2, True, "book"),
        rec("cubic", True, 0.2, False, "box", failure={"stage": "sendToRobot", "reason": "slip"}),
        rec("spherical", False, 1.0, False, "ball", failure={"stage": "im", "reason": "none"}),
        rec("spherical", True, 0.0, None, "ball"),  # dry run: no grasp measured
    ]
    table = aggregate(records)
    cubic = table["per_shape"]["cubic"]
    assert cubic["n"] == 4
    assert cubic["detection"] == pytest.approx(75.0)
    assert cubic["d_h"] == pytest.approx(0.2)
    # the paper's grasp: 1 of the 3 detected trials held; over all trials 2 of 4
    assert cubic["grasp"] == pytest.approx(100 / 3) and cubic["n_detected_grasp"] == 3
    assert cubic["grasp_all"] == pytest.approx(50.0)
    assert cubic["avg"] == pytest.approx((75.0 + 100 / 3) / 2)
    lo, hi = cubic["detection_ci"]
    assert lo == pytest.approx(30.06, abs=0.01) and hi == pytest.approx(95.44, abs=0.01)
    assert cubic["d_h_ci"][0] <= 0.2 <= cubic["d_h_ci"][1]
    sph = table["per_shape"]["spherical"]
    assert (sph["detection"], sph["d_h"], sph["grasp_all"], sph["n_grasp"]) == (50.0, 0.5, 0.0, 1)
    assert sph["grasp"] is None and sph["avg"] is None  # no detected trial was executed
    assert set(table["per_shape"]) == {"cubic", "spherical"}  # no trial, no row
    overall = table["overall"]
    assert overall["detection"] == pytest.approx(400 / 6)
    assert overall["grasp_all"] == pytest.approx(40.0)  # 2 of the 5 executed
    assert overall["grasp"] == pytest.approx(100 / 3)
    assert table["failures"] == {"sendToRobot": {"slip": 2}, "im": {"none": 1}}
    assert table["per_class"]["book"]["grasp"] == 100.0
    assert summarise([])["detection"] is None
    assert trials_csv(records).count("\n") == 7


def test_a_sweep_merges_shards_and_rows_per_reasoner(tmp_path: Path) -> None:
    a = [rec("cubic", True, 0.1, True, "book"), rec("cubic", False, 0.3, False, "box")]
    b = [rec("cubic", True, 0.1, False, "box", k=1)]
    for job, (reasoner, trials) in enumerate([("mln", a[:1]), ("mln", a[1:]), ("svm_kb", b)]):
        doc = {"reasoner": reasoner, "features": "all_location", "trials": trials}
        (tmp_path / str(job)).mkdir()
        (tmp_path / str(job) / "robot_trials.json").write_text(json.dumps(doc))
    (tmp_path / "3").mkdir()
    (tmp_path / "3" / "robot_trials.json").write_text("{half")  # skipped
    table = write_combined_trials(tmp_path)
    assert table is not None and list(table["rows"]) == ["mln/all_location", "svm_kb/all_location"]
    mln = table["rows"]["mln/all_location"]
    assert mln["n_trials"] == 2 and mln["per_shape"]["cubic"]["detection"] == 50.0
    assert (tmp_path / "combined_robot_trials.png").stat().st_size > 1000
    assert "paper" in (tmp_path / "combined_robot_trials.md").read_text()
    assert combine_trials([])["rows"] == {}


# -- fake stages: the task end to end without a simulator -----------------------------------

CUBE_V = np.array([[x, y, z] for x in (-0.05, 0.05) for y in (-0.05, 0.05) for z in (0, 0.1)])
# 12 outward triangles; region 1 the top (z = 0.1), 3 the bottom, 2 the sides
CUBE_F = np.array(
    [
        [1, 5, 7], [1, 7, 3], [0, 2, 6], [0, 6, 4],  # top, bottom
        [0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5],  # x-, x+
        [0, 4, 5], [0, 5, 1], [2, 3, 7], [2, 7, 6],  # y-, y+
    ]
)  # fmt: skip
CUBE_R = np.array([1, 1, 3, 3, 2, 2, 2, 2, 2, 2, 2, 2])


class FakeEnv:
    def __init__(self, scene: str, location: str, name: str, seed: int) -> None:
        self.scene, self.location, self.name, self.seed = scene, location, name, seed
        cls = load_catalogue()[name]
        self.values = cls.values(location)
        self.pose = np.eye(4)
        self.pose[:3, 3] = [0.6, 0.0, 0.7]
        ext = np.eye(4)
        ext[:3, 3] = [0.0, 0.0, 1.5]  # the camera above and before the object
        self.frame = CameraFrame(
            np.full((8, 8, 3), seed % 3, np.uint8),  # the seed's residue, for the fake stages
            np.ones((8, 8)),
            np.ones((8, 8), np.int32),
            np.eye(3),
            ext,
            target_id=1,
            truth=Truth(object=name, scene=scene, values=self.values),
        )

    def observe(self) -> CameraFrame:
        return self.frame

    def gripper(self) -> Gripper:
        return Gripper(max_opening_m=0.09, tip_reach_m=0.02)

    def truth(self) -> Truth:
        return Truth(
            object=self.name,
            scene=self.scene,
            values=self.values,
            object_pose=self.pose,
            mesh=ObjectMesh(CUBE_V, CUBE_F, CUBE_R),
        )


@dataclass
class Empty:
    pass


class FakePlugin:
    """Scenes that count their episodes; perception that fails on seeds ≡ 2 (mod 3); a robot
    that slips on seeds ≡ 1 (mod 3) and crashes on the book's seeds ≡ 0 (mod 3)."""

    def __init__(self) -> None:
        self.episodes: list[tuple[str, int]] = []

    @hookimpl
    def register_scenes(self, register: Register) -> None:
        from graspaff.catalogue import SCENE_LOCATIONS

        plugin = self

        class Scene:
            def __init__(self, name: str) -> None:
                self.name = name

            def build(self, robot: Any = None, ik: Any = None) -> None: ...

            def initialize(self, seed: int, object_name: str | None = None) -> FakeEnv:
                assert object_name is not None
                plugin.episodes.append((object_name, seed))
                return FakeEnv(self.name, SCENE_LOCATIONS[self.name], object_name, seed)

        def factory(name: str) -> Any:
            return lambda config: Scene(name)

        for name in SCENE_LOCATIONS:
            register(name, factory(name), Empty)

    @hookimpl
    def register_image_to_labels(self, register: Register) -> None:
        def perceive(frame: CameraFrame) -> Labels | NoResult:
            assert frame.truth is not None and frame.truth.values is not None
            if frame.rgb[0, 0, 0] == 2:
                return NoResult("imageToLabels", "nothing_detected", "no object in view")
            return Labels.certain(frame.truth.values)

        register("fake", lambda config: perceive, Empty)

    @hookimpl
    def register_regions_from_cloud(self, register: Register) -> None:
        def regions(frame: CameraFrame) -> Regions:
            # what the camera sees of each region (the bottom, region 3, is hidden: d_h 1)
            pose = np.eye(4)
            pose[:3, 3] = [0.6, 0.0, 0.7]
            rng = np.random.default_rng(1)
            cam = frame.extrinsics[:3, 3]
            return Regions(
                {
                    r: Region(
                        r,
                        mesh_region_points(CUBE_V, CUBE_F, CUBE_R, r, pose, rng=rng, view_from=cam),
                    )
                    for r in (1, 2)
                }
                | {3: Region(3, CUBE_V[[0, 2, 4, 6]] + pose[:3, 3])}
            )

        register("fake", lambda config: regions, Empty)

    @hookimpl
    def register_extract_grasp_pose(self, register: Register) -> None:
        register(
            "fake",
            lambda config: (
                lambda patch, frame, scene: GripperPose(
                    np.array([float(patch.label), 0.0, 0.0]), np.eye(3)
                )
            ),
            Empty,
        )

    @hookimpl
    def register_send_to_robot(self, register: Register) -> None:
        def send(pose: GripperPose, env: FakeEnv) -> ExecutionResult:
            if env.name == "book" and env.seed % 3 == 0:
                raise RuntimeError("the simulator crashed")
            if env.seed % 3 == 1:
                return ExecutionResult(False, "slipped", extra={"detail": "lost it"})
            return ExecutionResult(True, "ok", 0.1, contact_region=int(pose.position[0]))

        register("fake", lambda config: send, Empty)


def fake_run(tmp_path: Path, plugin: FakePlugin, **trials: Any) -> tuple[dict, DictConfig]:
    pm = get_plugin_manager([graspaff.builtin, plugin], entry_points=False)
    registries: Registries = load_registries(pm)
    task = {
        "name": "robot_trials",
        "classes": ["mug", "book"],
        "per_class": 3,
        "jobs": 1,
        "figures": False,
        "compare": ["l1_logistic:categorical"],
        **trials,
    }
    cfg = OmegaConf.merge(
        OmegaConf.structured(GraspaffConfig),
        {
            "task": task,
            "reasoner": {"name": "l1_logistic"},
            "scene": {"name": "office"},
            "perception": {"name": "fake"},
            "regions": {"name": "fake"},
            "select": {"name": "best"},
            "grasp_pose": {"name": "fake"},
            "send": {"name": "fake"},
            "dataset": {"name": "embedded", "n_worlds": 300},
        },
    )
    assert isinstance(cfg, DictConfig)
    run = registries["task"].build(task)
    assert isinstance(run, RobotTrialsTask)
    doc = run(cfg, RunContext(registries, tmp_path, None))
    return doc, cfg


def test_failures_are_recorded_and_the_experiment_continues(tmp_path: Path) -> None:
    plugin = FakePlugin()
    doc, _ = fake_run(tmp_path, plugin)
    assert len(doc["trials"]) == 6 and doc["complete"]
    by_seed = {t["seed"] % 1000: t for t in doc["trials"] if t["class"] == "mug"}
    assert by_seed[0]["failure"] is None and by_seed[0]["result"]["success"]
    assert by_seed[1]["failure"]["reason"] == "slipped" and by_seed[1]["grasp"] is False
    assert by_seed[2]["failure"] == {
        "stage": "imageToLabels",
        "reason": "nothing_detected",
        "detail": "no object in view",
    }
    assert by_seed[2]["d_h"] == 1.0 and by_seed[2]["detection"] is False
    book = {t["seed"] % 1000: t for t in doc["trials"] if t["class"] == "book"}
    crashed = [t for t in book.values() if (t["failure"] or {}).get("stage") == "exception"]
    assert [t["seed"] % 3 for t in crashed] == [0]
    assert crashed[0]["failure"]["reason"] == "RuntimeError" and crashed[0]["grasp"] is False
    assert doc["failures"]["exception"] == {"RuntimeError": 1}
    # the KB never saw the class it is tested on
    assert {t["kb"]["held_out"] for t in doc["trials"]} == {"mug", "book"}
    assert "l1_logistic:categorical" in doc["compare"]
    saved = json.loads((tmp_path / "robot_trials.json").read_text())
    assert set(saved["per_shape"]) == {"cubic", "cylindrical"}
    for key in ("detection", "d_h", "grasp", "avg", "n"):
        assert key in saved["per_shape"]["cubic"]
    assert (tmp_path / "robot_trials.csv").read_text().count("\n") == 7
    assert (tmp_path / "fig5_weights.png").exists() and (tmp_path / "table2.png").exists()


def test_the_seen_protocol_fits_one_kb_on_every_class(tmp_path: Path) -> None:
    doc, _ = fake_run(tmp_path, FakePlugin(), protocol="seen")
    assert doc["protocol"] == "seen" and "seen protocol" in doc["kb"]
    assert {t["kb"]["held_out"] for t in doc["trials"]} == {None}
    assert all("every class (seen)" in t["kb"]["source"] for t in doc["trials"])
    assert doc["oracle"] == []
    with pytest.raises(ConfigError, match=r"task.protocol='both': expected zero_shot or seen"):
        fake_run(tmp_path / "bad", FakePlugin(), protocol="both")


def test_a_rerun_resumes_and_reruns_corrupt_or_stale_files(tmp_path: Path) -> None:
    plugin = FakePlugin()
    first, _ = fake_run(tmp_path, plugin)
    assert len(plugin.episodes) == 6
    files = sorted((tmp_path / "trials").glob("*.json"))
    assert len(files) == 6
    text = files[0].read_text()
    files[0].write_text(text[: len(text) // 2])  # a partial write
    stale = json.loads(files[1].read_text())
    stale["fingerprint"] = "0" * 16
    files[1].write_text(json.dumps(stale))
    again = FakePlugin()
    second, _ = fake_run(tmp_path, again)
    assert len(again.episodes) == 2  # only the two invalid trials ran again
    invalid = second["invalid_on_resume"]
    assert set(invalid) == {files[0].stem, files[1].stem}
    assert "corrupt or partial" in invalid[files[0].stem]
    assert "fingerprint" in invalid[files[1].stem]
    assert [t["id"] for t in second["trials"]] == [t["id"] for t in first["trials"]]
    assert second["per_shape"] == first["per_shape"]
    third = FakePlugin()
    fake_run(tmp_path, third)
    assert third.episodes == []  # everything done: nothing runs


class InterruptedPlugin(FakePlugin):
    """Ctrl-C arrives while the ``at``-th episode is being set up."""

    def __init__(self, at: int) -> None:
        super().__init__()
        self.at = at

    @hookimpl
    def register_scenes(self, register: Register) -> None:
        plugin = self

        def wrapped(name: str, factory: Any, schema: Any) -> None:
            def build(config: Any) -> Any:
                scene = factory(config)
                initialize = scene.initialize

                def interruptible(seed: int, object_name: str | None = None) -> Any:
                    if len(plugin.episodes) + 1 == plugin.at:
                        raise KeyboardInterrupt
                    return initialize(seed, object_name)

                scene.initialize = interruptible
                return scene

            register(name, build, schema)

        FakePlugin.register_scenes(self, wrapped)


def test_ctrl_c_keeps_the_finished_trials_and_a_rerun_finishes_the_rest(tmp_path: Path) -> None:
    clean, _ = fake_run(tmp_path / "clean", FakePlugin())
    stopped = InterruptedPlugin(at=4)
    with pytest.raises(KeyboardInterrupt):
        fake_run(tmp_path, stopped)
    assert len(stopped.episodes) == 3
    partial = json.loads((tmp_path / "robot_trials.json").read_text())
    assert partial["complete"] is False and len(partial["trials"]) == 3
    files = sorted((tmp_path / "trials").glob("*.json"))
    assert len(files) == 3 and all(json.loads(f.read_text())["id"] == f.stem for f in files)
    again = FakePlugin()
    resumed, _ = fake_run(tmp_path, again)
    assert len(again.episodes) == 3  # only the trials Ctrl-C stopped
    assert resumed["complete"] is True and resumed["invalid_on_resume"] == {}
    assert [t["id"] for t in resumed["trials"]] == [t["id"] for t in clean["trials"]]
    assert resumed["per_shape"] == clean["per_shape"]


# -- the simulator ---------------------------------------------------------------------------

CLI = [sys.executable, "-m", "graspaff"]


@pytest.mark.slow
@pytest.mark.sim
@pytest.mark.skipif(not HAS_SIM, reason="no simulator")
def test_a_tiny_real_run_in_the_simulator(tmp_path: Path) -> None:
    run = tmp_path / "run"
    args = [
        *CLI,
        "task=robot_trials",
        "+reasoner=l1_logistic",
        "task.classes=[box]",
        "task.per_class=1",
        "task.compare=[l1_logistic:categorical]",
        f"hydra.run.dir={run}",
    ]
    done = subprocess.run(args, capture_output=True, text=True, timeout=240, cwd=tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    doc = json.loads((run / "robot_trials.json").read_text())
    (trial,) = doc["trials"]
    assert trial["class"] == "box" and trial["scene"] == "kitchen"
    assert trial["kb"]["held_out"] == "box"
    assert trial["result"] is not None or trial["failure"] is not None
    assert 0.0 <= trial["d_h"] <= 1.0
    assert set(doc["per_shape"]) == {"cubic"}
    assert (run / "trials" / "box-kitchen-000.png").exists()
    assert "Table II" in done.stdout


@pytest.mark.slow
@pytest.mark.sim
@pytest.mark.skipif(not HAS_SIM, reason="no simulator")
@pytest.mark.skipif(
    importlib.util.find_spec("hydra_plugins.hydra_submitit_launcher") is None,
    reason="hydra-submitit-launcher not installed",
)
def test_shards_run_through_the_submitit_local_launcher(tmp_path: Path) -> None:
    sweep = tmp_path / "sweep"
    args = [
        sys.executable,
        "-m",
        "graspaff",
        "-m",
        "task=robot_trials",
        "hydra/launcher=submitit_local",
        "hydra.launcher.timeout_min=5",
        "+reasoner=l1_logistic",
        "perception=oracle",
        "send=dry_run",
        "task.classes=[box]",
        "task.per_class=2",
        "task.compare=[]",
        "task.figures=false",
        "task.shard=0,1",
        "task.num_shards=2",
        f"hydra.sweep.dir={sweep}",
    ]
    done = subprocess.run(args, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    shards = sorted(sweep.glob("*/robot_trials.json"))
    assert len(shards) == 2
    assert {len(json.loads(p.read_text())["trials"]) for p in shards} == {1}
    combined = json.loads((sweep / "combined_robot_trials.json").read_text())
    assert combined["rows"]["l1_logistic/all_location"]["n_trials"] == 2


def test_failures_are_put_down_to_a_cause_and_retries_are_counted() -> None:
    from graspaff.trials.aggregate import failure_causes, recovered

    def rec(failure: dict[str, str] | None, tries: list[tuple[int, str]], chosen: int) -> dict:
        return {
            "failure": failure,
            "grasp": failure is None,
            "chosen_region": chosen,
            "selected": {"region": tries[-1][0]},
            "tries": [{"region": r, "stage": "sendToRobot", "reason": why} for r, why in tries],
        }

    records = [
        rec(None, [(1, "ok")], 1),
        rec(None, [(2, "missed"), (2, "ok")], 2),
        rec(None, [(3, "unreachable"), (1, "ok")], 3),
        rec({"stage": "sendToRobot", "reason": "wrong_region"}, [(1, "wrong_region")], 1),
        rec({"stage": "sendToRobot", "reason": "slipped"}, [(1, "slipped"), (1, "slipped")], 1),
        rec({"stage": "extractGraspPose", "reason": "too_wide"}, [(1, "x")], 1),
        rec({"stage": "imageToLabels", "reason": "bad image"}, [(1, "x")], 1),
    ]
    assert failure_causes(records) == {
        "perception": 1,
        "region": 1,
        "pose": 1,
        "execution": 1,
        "other": 0,
    }
    assert recovered(records) == {
        "retried": 2,
        "retried_held": 1,
        "next_region": 1,
        "next_region_held": 1,
    }
