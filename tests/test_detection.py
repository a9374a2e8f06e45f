"""``task=detection``: the expected task of every robot-test class at each of its locations."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from rich.console import Console

import graspaff.builtin
from graspaff.catalogue import load_catalogue
from graspaff.cli import config_dir, run_task
from graspaff.config import store_configs
from graspaff.metrics import wilson_interval
from graspaff.plugins import get_plugin_manager, load_registries
from graspaff.registry import ConfigError
from graspaff.sweep import write_combined_detection
from graspaff.tasks.detection import (
    Case,
    bayes_posterior,
    cases_of,
    ceiling,
    rates,
    score_case,
)
from graspaff.types import Selection

REGISTRIES = load_registries(get_plugin_manager([graspaff.builtin], entry_points=False))


def compose_cfg(*overrides: str):
    store_configs(REGISTRIES)
    with initialize_config_dir(str(config_dir()), version_base="1.3"):
        return compose("config", overrides=list(overrides))


def test_a_case_is_scored_against_the_shares_at_its_location() -> None:
    mug = load_catalogue()["mug"]
    kitchen = Case("mug", "kitchen", "glass", "smooth")
    office = Case("mug", "office", "glass", "smooth")
    pour_handle = score_case(mug, kitchen, Selection("to_pour", 3, 0.5, False))
    assert (pour_handle["expected"], pour_handle["acceptable"], pour_handle["pair"]) == (
        True,
        True,
        True,
    )
    pour_rim = score_case(mug, kitchen, Selection("to_pour", 1, 0.5, False))
    assert pour_rim["expected"] and not pour_rim["pair"]
    contain = score_case(mug, kitchen, Selection("to_contain", 2, 0.5, False))
    assert not contain["expected"] and contain["acceptable"]  # share 0.35
    hand_over = score_case(mug, kitchen, Selection("to_hand_over", 1, 0.5, False))
    assert not hand_over["acceptable"]  # share 0.10
    assert score_case(mug, office, Selection("to_hand_over", 1, 0.5, False))["pair"]
    assert not score_case(mug, office, None)["expected"]


def test_rates_and_intervals() -> None:
    rows = [
        {"context": "cubic", "expected": e, "acceptable": True, "pair": False}
        for e in (True, True, False, True)
    ]
    out = rates(rows)
    assert out["n"] == 4 and out["expected"] == 75.0 and out["pair"] == 0.0
    lo, hi = wilson_interval(3, 4)
    assert out["expected_ci"] == pytest.approx([100 * lo, 100 * hi])
    assert 0.0 < lo < 0.75 < hi < 1.0
    assert list(out["per_shape"]) == ["cubic"]


def test_the_cases_are_the_robot_classes_locations_and_instances() -> None:
    cat = load_catalogue()
    mug = cat["mug"]
    assert len(cases_of(mug)) == len(mug.locations) * len(mug.materials) * len(mug.textures)
    assert sum(len(cases_of(c)) for c in cat.robot_test_classes()) == 148


def test_the_bayes_ceiling_under_the_catalogues_generator() -> None:
    cat = load_catalogue()
    full = ceiling(cat, ["shape", "material", "texture", "category", "location"])
    assert full["n"] == 148
    assert full["expected"] == pytest.approx(100 * 115 / 148)  # 77.7 %
    assert ceiling(cat, ["category"])["expected"] == pytest.approx(100 * 54 / 148)  # 36.5 %
    # a mug in a dining room: the glass/plastic cylinders of the crockery there disagree
    post = bayes_posterior(cat, cat["mug"].values("diningroom"), ["shape", "category"])
    assert {a for a, _ in post} >= {"to_pour", "to_contain"}


def test_detection_runs_both_protocols_and_writes_json(tmp_path: Path) -> None:
    cfg = compose_cfg(
        "task=detection", "+reasoner=l1_logistic", "dataset.name=embedded", "dataset.n_worlds=300"
    )
    console = Console(record=True, width=140)
    result = run_task(cfg, REGISTRIES, tmp_path, console)
    saved = json.loads((tmp_path / "detection.json").read_text())
    assert saved["reasoner"] == "l1_logistic" and saved["perception"] == "oracle"
    for protocol in ("zero_shot", "seen"):
        block = saved[protocol]
        assert block["n"] == 148 and set(block["per_shape"]) == {
            "cubic",
            "cylindrical",
            "irregular",
            "spherical",
        }
        assert block["pair"] <= block["expected"] <= block["acceptable"]
        cases = saved["cases"][protocol]
        assert block["expected"] == pytest.approx(
            100 * sum(c["expected"] for c in cases) / len(cases)
        )
    assert result["seen"]["expected"] == saved["seen"]["expected"]
    assert saved["ceiling"]["expected"] >= saved["seen"]["expected"]
    assert "zero_shot" in console.export_text()


def test_a_sweep_combines_one_row_per_reasoner(tmp_path: Path) -> None:
    block = {"expected": 50.0, "acceptable": 75.0, "pair": 25.0, "n": 4}
    for job, reasoner in enumerate(["l1_logistic", "mln"]):
        (tmp_path / str(job)).mkdir()
        doc = {"reasoner": reasoner, "features": "all_location", "zero_shot": block, "seen": block}
        (tmp_path / str(job) / "detection.json").write_text(json.dumps(doc))
    (tmp_path / "2").mkdir()
    (tmp_path / "2" / "detection.json").write_text("{half")  # skipped
    table = write_combined_detection(tmp_path, Console(quiet=True))
    assert table is not None
    assert list(table["rows"]) == ["mln/all_location", "l1_logistic/all_location"]
    md = (tmp_path / "combined_detection.md").read_text()
    assert "| mln/all_location | 50.0 | 75.0 | 25.0 | 50.0 | 75.0 | 25.0 | — |" in md
    assert write_combined_detection(tmp_path / "2") is None


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["task.protocols=[sideways]"], r"task.protocols: unknown \['sideways'\]"),
        (["dataset.path=/nowhere"], "learns from the embedded catalogue"),
        (["task.labels=cnn"], "task.labels='cnn' is not supported"),
    ],
)
def test_detection_refuses_what_it_cannot_score(
    tmp_path: Path, overrides: list[str], message: str
) -> None:
    cfg = compose_cfg(
        "task=detection", "+reasoner=l1_logistic", "dataset.name=embedded", *overrides
    )
    with pytest.raises(ConfigError, match=message):
        run_task(cfg, REGISTRIES, tmp_path, Console(quiet=True))
