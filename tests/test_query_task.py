"""``task=query``: the ranked GA_r list for one object, and clear errors on bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from rich.console import Console

import graspaff.builtin
from graspaff.cli import config_dir, run_task
from graspaff.config import store_configs
from graspaff.plugins import get_plugin_manager, load_registries
from graspaff.reasoners.common import UnknownAttributeValue
from graspaff.registry import GraspaffError

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "datasets" / "ardon2019"
QUIET = Console(quiet=True)
REGISTRIES = load_registries(get_plugin_manager([graspaff.builtin], entry_points=False))
SMALL = ["dataset.name=embedded", "dataset.n_worlds=300"]


def compose_cfg(*overrides: str):
    store_configs(REGISTRIES)
    with initialize_config_dir(str(config_dir()), version_base="1.3"):
        return compose("config", overrides=list(overrides))


@pytest.mark.parametrize(
    "name",
    [n for n in ("l1_logistic", "decision_tree", "mln", "svm_kb") if n in REGISTRIES["reasoner"]],
)
def test_query_ranks_pairs_and_writes_json(tmp_path, name) -> None:
    cfg = compose_cfg("task=query", f"+reasoner={name}", "task.top_k=5", *SMALL)
    console = Console(record=True, width=120)
    result = run_task(cfg, REGISTRIES, tmp_path, console)
    saved = json.loads((tmp_path / "query.json").read_text())
    assert saved == json.loads(json.dumps(result))
    ranked = saved["ranked"]
    assert len(ranked) == 5 and saved["n_pairs"] > 5
    assert [r["p"] for r in ranked] == sorted((r["p"] for r in ranked), reverse=True)
    assert saved["evidence"] == {
        "shape": "cylinder",
        "material": "glass",
        "texture": "smooth",
        "category": "crockery",
        "location": "kitchen",
    }
    assert ranked[0]["affordance"] in {"to_contain", "to_pour", "to_hand_over"}
    text = console.export_text()
    assert "affordance" in text and ranked[0]["affordance"] in text
    if name == "mln":
        assert saved["explanation"] and "explanation" in text


def test_feature_set_limits_the_evidence(tmp_path) -> None:
    cfg = compose_cfg(
        "task=query", "+reasoner=l1_logistic", "features=categorical", "task.shape=null", *SMALL
    )
    result = run_task(cfg, REGISTRIES, tmp_path, QUIET)
    assert result["evidence"] == {"category": "crockery"}
    assert result["ignored"] == ["location", "material", "texture"]


def test_unknown_value_lists_the_vocabulary(tmp_path) -> None:
    cfg = compose_cfg("task=query", "+reasoner=l1_logistic", "task.material=unobtainium", *SMALL)
    with pytest.raises(UnknownAttributeValue) as info:
        run_task(cfg, REGISTRIES, tmp_path, QUIET)
    assert isinstance(info.value, GraspaffError)
    assert "unobtainium" in str(info.value) and "glass" in str(info.value)
    assert not (tmp_path / "query.json").exists()


@pytest.mark.slow
def test_query_from_the_command_line(tmp_path) -> None:
    args = [
        sys.executable,
        "-m",
        "graspaff",
        "task=query",
        "+reasoner=l1_logistic",
        "task.shape=cube",
        "task.material=cardboard",
        "task.texture=smooth",
        "task.category=work_tool",
        "task.location=office",
        f"hydra.run.dir={tmp_path}",
    ]
    args += [f"dataset.path={SHARED}"] if SHARED.exists() else SMALL
    done = subprocess.run(args, capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    saved = json.loads((tmp_path / "query.json").read_text())
    assert saved["ranked"] and saved["evidence"]["shape"] == "cube"
    bad = subprocess.run(
        [*args[:4], "task.location=moon", f"hydra.run.dir={tmp_path}/bad", *SMALL],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert bad.returncode == 2
    assert "moon" in bad.stdout and "kitchen" in bad.stdout


@pytest.mark.skipif("mln" not in REGISTRIES["reasoner"], reason="graspaff.mln absent")
def test_scored_query_values_are_soft_evidence(tmp_path) -> None:
    from graspaff.tasks.query import parse_scores

    assert parse_scores("shape", "cube") == {"cube": 1.0}
    assert parse_scores("shape", "cube:0.7, sphere:0.3") == {"cube": 0.7, "sphere": 0.3}
    for bad in ("cube:x", "cube:-1", "cube:0,sphere:0", ":0.5"):
        with pytest.raises(GraspaffError):
            parse_scores("shape", bad)
    base = [
        "task=query",
        "+reasoner=mln",
        "reasoner.soft_evidence=jeffrey",
        "features=visual",
        *SMALL,
    ]
    answers: dict[str, dict] = {}
    for shape in ("cylinder", "cube", "'cylinder:0.5,cube:0.5'"):
        cfg = compose_cfg(*base, f"task.shape={shape}")
        answers[shape] = run_task(cfg, REGISTRIES, tmp_path / str(len(answers)), QUIET)
    soft = answers["'cylinder:0.5,cube:0.5'"]
    assert soft["evidence"]["shape"] == {"cylinder": 0.5, "cube": 0.5}
    for affordance, p in soft["affordances"].items():
        a, b = (
            answers["cylinder"]["affordances"][affordance],
            answers["cube"]["affordances"][affordance],
        )
        assert p == pytest.approx(0.5 * a + 0.5 * b, abs=1e-9)  # Jeffrey's rule: the mixture
    cfg = compose_cfg(*base, "task.shape='cylinder:0.5,unobtainium:0.5'")
    with pytest.raises(UnknownAttributeValue):
        run_task(cfg, REGISTRIES, tmp_path / "bad", QUIET)
