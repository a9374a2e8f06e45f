"""The zero-shot protocol (paper Table I): signature splits, the AUC, the task's files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from rich.console import Console

import graspaff.builtin
import graspaff.tasks.zero_shot as zs
from graspaff.cli import config_dir, run_task
from graspaff.config import store_configs
from graspaff.data import embedded_worlds, read_worlds, split_by_signature
from graspaff.plugins import get_plugin_manager, load_registries
from graspaff.reasoners.common import mean_affordance_auc
from graspaff.registry import ConfigError
from graspaff.tasks.zero_shot import evaluate_seed, summarise
from graspaff.types import World

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "datasets" / "ardon2019"
QUIET = Console(quiet=True)
REGISTRIES = load_registries(get_plugin_manager([graspaff.builtin], entry_points=False))


def compose_cfg(*overrides: str):
    store_configs(REGISTRIES)
    with initialize_config_dir(str(config_dir()), version_base="1.3"):
        return compose("config", overrides=list(overrides))


def location_worlds(n: int, seed: int) -> list[World]:
    """Affordance decided by the location alone; the signatures carry no information."""
    rng = np.random.default_rng(seed)
    by_location = {"kitchen": "to_pour", "office": "to_write", "bathroom": "to_clean"}
    worlds = []
    for _ in range(n):
        location = str(rng.choice(list(by_location)))
        values = {
            "shape": str(rng.choice(["cube", "sphere", "cylinder", "irregular"])),
            "material": str(rng.choice(["glass", "plastic", "rubber"])),
            "texture": str(rng.choice(["smooth", "bumpy"])),
            "category": str(rng.choice(["crockery", "work_tool"])),
            "location": location,
        }
        worlds.append(World(values, by_location[location], "2"))
    return worlds


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_no_test_signature_is_in_training(seed) -> None:
    worlds = read_worlds(SHARED / "data.txt") if SHARED.exists() else embedded_worlds(400, 0, 0.1)
    train, test = split_by_signature(worlds, 0.3, seed)
    assert sorted(train + test) == list(range(len(worlds)))
    train_sigs = {worlds[i].signature() for i in train}
    assert not train_sigs & {worlds[i].signature() for i in test}
    assert 0.3 <= len(test) / len(worlds) < 0.5


def test_auc_known_answers() -> None:
    truth = ["a", "b", "a", "c", "b"]
    onehot = np.array([[t == k for k in "abc"] for t in truth], dtype=float)
    assert mean_affordance_auc(truth, "abc", onehot)[0] == pytest.approx(1.0)
    assert mean_affordance_auc(truth, "abc", 1 - onehot)[0] == pytest.approx(0.0)
    assert mean_affordance_auc(truth, "abc", np.ones((5, 3)))[0] == pytest.approx(0.5)
    # "d" never occurs in the test set: it does not count
    mean, per = mean_affordance_auc(truth, "abcd", np.hstack([onehot, np.zeros((5, 1))]))
    assert mean == pytest.approx(1.0) and set(per) == {"a", "b", "c"}
    assert summarise([0.5]) == (0.5, 0.0)
    assert summarise([0.6, 0.8])[1] == pytest.approx(np.std([0.6, 0.8], ddof=1))


@pytest.mark.parametrize("name", ["l1_logistic", "decision_tree"])
def test_protocol_on_a_case_with_a_known_answer(name) -> None:
    worlds = location_worlds(300, 0)
    make = lambda: REGISTRIES["reasoner"].build(name)  # noqa: E731
    with_location = evaluate_seed(make, worlds, ["shape", "location"], seed=0)
    assert with_location["auc"] > 0.99
    without = evaluate_seed(make, worlds, ["shape", "material", "texture"], seed=0)
    assert 0.3 < without["auc"] < 0.7  # nothing to learn from the signature alone


def test_task_writes_json_and_csv_and_resumes(tmp_path, monkeypatch) -> None:
    cfg = compose_cfg(
        "task=zero_shot",
        "+reasoner=l1_logistic",
        "features=visual",
        "dataset.name=embedded",
        "dataset.n_worlds=300",
        "seeds=[0,1]",
    )
    result = run_task(cfg, REGISTRIES, tmp_path, Console(file=None, quiet=True))
    saved = json.loads((tmp_path / "zero_shot.json").read_text())
    assert {"reasoner", "features", "seeds", "mean_auc", "std_auc", "per_seed"} <= set(saved)
    assert saved["reasoner"] == "l1_logistic" and saved["features"] == "visual"
    assert saved["seeds"] == [0, 1] and len(saved["per_seed"]) == 2
    assert saved["mean_auc"] == pytest.approx(np.mean(saved["per_seed"]))
    assert result["mean_auc"] == saved["mean_auc"]
    lines = (tmp_path / "zero_shot.csv").read_text().splitlines()
    assert lines[0].startswith("reasoner,features,seed,auc") and len(lines) == 1 + 2 + 2

    def fail(*args, **kwargs):
        raise AssertionError("a finished seed was recomputed")

    monkeypatch.setattr(zs, "evaluate_seed", fail)
    again = run_task(cfg, REGISTRIES, tmp_path, QUIET)
    assert again["per_seed"] == saved["per_seed"]
    cfg3 = compose_cfg(
        "task=zero_shot",
        "+reasoner=l1_logistic",
        "features=visual",
        "dataset.name=embedded",
        "dataset.n_worlds=300",
        "seeds=[0,1,2]",
    )
    with pytest.raises(AssertionError, match="recomputed"):  # seed 2 is new: computed
        run_task(cfg3, REGISTRIES, tmp_path, QUIET)


def test_bad_settings_fail_clearly(tmp_path) -> None:
    cfg = compose_cfg(
        "task=zero_shot",
        "+reasoner=l1_logistic",
        "seeds=[]",
        "dataset.name=embedded",
        "dataset.n_worlds=100",
    )
    with pytest.raises(ConfigError, match="seeds"):
        run_task(cfg, REGISTRIES, tmp_path, QUIET)
    cfg = compose_cfg(
        "task=zero_shot",
        "+reasoner=l1_logistic",
        "task.test_fraction=1.5",
        "dataset.name=embedded",
        "dataset.n_worlds=100",
    )
    with pytest.raises(ConfigError, match="test_fraction"):
        run_task(cfg, REGISTRIES, tmp_path, QUIET)
