"""The plugin examples in docs/plugins.md run, register, and do what they say."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from omegaconf import OmegaConf

from graspaff.config import GraspaffConfig
from graspaff.data import embedded_worlds
from graspaff.pipeline import Stages, run_algorithm1
from graspaff.plugins import get_plugin_manager, load_registries
from graspaff.registry import Registries, RunContext
from graspaff.types import (
    CameraFrame,
    ExecutionResult,
    GraspAffordance,
    GraspScene,
    Gripper,
    GripperPose,
    Labels,
    NoResult,
    Regions,
    Selection,
    Truth,
)

DOC = Path(__file__).resolve().parents[1] / "docs" / "plugins.md"


def hook_examples() -> dict[str, str]:
    """The python block under each ``## register_*`` heading."""
    sections = re.split(r"^## ", DOC.read_text(), flags=re.M)[1:]
    examples = {}
    for section in sections:
        hook = section.split()[0]
        blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
        if hook.startswith("register_") and blocks:
            examples[hook] = blocks[0]
    return examples


@pytest.fixture(scope="module")
def registries() -> Registries:
    plugins = []
    for code in hook_examples().values():
        namespace: dict[str, Any] = {}
        exec(compile(code, str(DOC), "exec"), namespace)  # our own documentation, not input
        plugins += [
            v() for k, v in namespace.items() if k.endswith("Plugin") and isinstance(v, type)
        ]
    return load_registries(get_plugin_manager(plugins, entry_points=False))


def frame() -> CameraFrame:
    depth = np.repeat(np.linspace(0.5, 0.8, 30)[:, None], 20, axis=1)
    segmentation = np.ones((30, 20), dtype=np.int32)
    rgb = np.full((30, 20, 3), 200, dtype=np.uint8)
    intrinsics = np.array([[50.0, 0, 10], [0, 50.0, 15], [0, 0, 1]])
    return CameraFrame(rgb, depth, segmentation, intrinsics, np.eye(4), target_id=1)


def test_every_stage_hook_has_an_example() -> None:
    assert set(hook_examples()) == {
        "register_semantic_relation",
        "register_image_to_labels",
        "register_regions_from_cloud",
        "register_select_grasp",
        "register_extract_grasp_pose",
        "register_send_to_robot",
        "register_tasks",
        "register_scenes,",
    }


def test_examples_work_as_a_pipeline(registries: Registries, tmp_path: Path) -> None:
    labels = registries["perception"].build("brightness")(frame())
    assert isinstance(labels, Labels) and labels.best("location") == "kitchen"

    kb = registries["reasoner"].build("pair_frequency")
    kb.fit(embedded_worlds(300, 0, 0.1), ["category"], np.random.default_rng(0))
    ga = kb.predict(Labels.certain({"category": "crockery"}))
    assert isinstance(ga, GraspAffordance) and np.isclose(ga.p.sum(), 1.0)
    visual = registries["reasoner"].build("pair_frequency")
    visual.fit(
        embedded_worlds(300, 0, 0.1), ["shape", "material", "texture"], np.random.default_rng(0)
    )
    unseen = visual.predict(Labels.certain({"shape": "cylinder", "material": "adamant"}))
    assert np.isclose(unseen.p.sum(), 1.0) and np.ptp(unseen.p) == 0.0

    regions = registries["regions"].build("height_bands")(frame())
    assert isinstance(regions, Regions) and regions.labels == (1, 2, 3)
    assert regions.regions[1].points[:, 2].min() >= regions.regions[3].points[:, 2].max()

    selection = registries["select"].build("most_likely_affordance")(ga, regions.labels, None)
    assert isinstance(selection, Selection) and selection.region in regions.labels

    class Env:
        def __init__(self, opening: float) -> None:
            self.opening = opening

        def observe(self) -> CameraFrame:
            return frame()

        def truth(self) -> Truth:
            return Truth(object="mug")

        def gripper(self) -> Gripper:
            return Gripper(max_opening_m=self.opening, tip_reach_m=0.02)

    scene = GraspScene(regions, Env(1.0).gripper())
    pose = registries["grasp_pose"].build({"name": "top_down", "max_width": 1.0})(
        regions.regions[selection.region], frame(), scene
    )
    assert isinstance(pose, GripperPose) and np.allclose(pose.approach, [0, 0, -1])
    narrow = registries["grasp_pose"].build("top_down")(regions.regions[1], frame(), scene)
    assert isinstance(narrow, NoResult) and narrow.reason == "too_wide"

    log = tmp_path / "grasps.jsonl"
    send = registries["send"].build({"name": "json_lines", "path": str(log)})
    result = send(pose, Env(1.0))
    assert isinstance(result, ExecutionResult)
    assert json.loads(log.read_text())["object"] == "mug"

    # the examples as Algorithm 1 calls them
    stages = Stages(
        perception=registries["perception"].build("brightness"),
        regions=registries["regions"].build("height_bands"),
        select=registries["select"].build("most_likely_affordance"),
        grasp_pose=registries["grasp_pose"].build({"name": "top_down", "max_width": 1.0}),
        send=send,
    )
    by_place = registries["reasoner"].build("pair_frequency")
    by_place.fit(embedded_worlds(300, 0, 0.1), ["location"], np.random.default_rng(0))
    out = run_algorithm1(Env(1.0), stages, by_place, strict=True)
    assert out.pose is not None and out.result is not None and out.result.reason == "not_executed"
    narrow_out = run_algorithm1(Env(0.001), stages, by_place, strict=True)
    assert narrow_out.result is None and narrow_out.failure is not None
    assert narrow_out.failure.reason == "too_wide"


def test_the_scene_example_registers_a_scene(registries: Registries) -> None:
    cfg = registries["scene"].get("workshop").configure()
    assert cfg.support_height == 0.78 and "box" in cfg.objects


def test_task_example_writes_its_counts(registries: Registries, tmp_path: Path) -> None:
    cfg = OmegaConf.merge(OmegaConf.structured(GraspaffConfig), {"task": {"name": "count_worlds"}})
    cfg.dataset.name, cfg.dataset.n_worlds = "embedded", 120
    task = registries["task"].build(cfg.task)
    counts = task(cfg, RunContext(registries, tmp_path))
    assert sum(counts.values()) == 120
    assert json.loads((tmp_path / "counts.json").read_text()) == counts
