from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from graspaff.plugins import load_registries
from graspaff.types import Labels, World


def worlds() -> list[World]:
    mug = {
        "shape": "cylinder",
        "material": "glass",
        "texture": "smooth",
        "category": "crockery",
        "location": "kitchen",
    }
    pen = {
        "shape": "elongated",
        "material": "plastic",
        "texture": "smooth",
        "category": "work_tool",
        "location": "office",
    }
    return (
        [World(mug, "to_pour", "3")] * 8
        + [World(pen, "to_write", "1")] * 8
        + [World(pen, "to_write", "3-2")]
    )


def test_installed_plugin_is_found_through_its_entry_point() -> None:
    impl = load_registries()["reasoner"].get("naive_bayes")
    assert impl.plugin == "naive_bayes"


def test_learns_which_region_serves_which_affordance() -> None:
    kb = load_registries()["reasoner"].build({"name": "naive_bayes"})
    kb.fit(
        worlds(), ["shape", "material", "texture", "category", "location"], np.random.default_rng(0)
    )
    ga = kb.predict(
        Labels.certain({"shape": "cylinder", "category": "crockery", "location": "kitchen"})
    )
    assert ga.ranked()[0][:2] == ("to_pour", 3)
    assert np.isclose(ga.p.sum(), 1.0) and np.allclose(ga.p_affordance, ga.p.sum(axis=1))
    assert ga.regions == (1, 3)  # the noisy "3-2" is dropped


def test_category_only_ignores_the_scene() -> None:
    kb = load_registries()["reasoner"].build({"name": "naive_bayes", "category_only": True})
    kb.fit(worlds(), ["shape", "location"], np.random.default_rng(0))
    a = kb.predict(Labels.certain({"category": "work_tool", "location": "kitchen"}))
    b = kb.predict(Labels.certain({"category": "work_tool", "location": "office"}))
    assert np.allclose(a.p, b.p)


def test_selected_by_config_on_the_command_line(tmp_path: Path) -> None:
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "graspaff",
            "task=zero_shot",
            "+reasoner=naive_bayes",
            "seeds=[0]",
            "dataset.name=embedded",
            "dataset.n_worlds=300",
            f"hydra.run.dir={tmp_path}",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    result = json.loads((tmp_path / "zero_shot.json").read_text())
    assert result["reasoner"] == "naive_bayes" and 0.5 < result["mean_auc"] <= 1.0
