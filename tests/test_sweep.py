"""The multirun callback: it finds the tasks the jobs ran and calls each task's combine; the
zero-shot jobs' combined table."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from omegaconf import OmegaConf

import graspaff.builtin
from graspaff.hookspecs import Register, hookimpl
from graspaff.plugins import get_plugin_manager, load_registries
from graspaff.sweep import (
    CombineResults,
    collect,
    combine,
    combine_sweep,
    sweep_tasks,
    to_markdown,
    write_combined,
)


@dataclass
class Empty:
    pass


def saved_config(folder: Path, task: str) -> None:
    """The job config Hydra saves in a job folder."""
    (folder / ".hydra").mkdir(parents=True)
    (folder / ".hydra" / "config.yaml").write_text(f"task:\n  name: {task}\nseed: 0\n")


def fake_job(sweep: Path, job: str, reasoner: str, features: str, mean: float) -> None:
    folder = sweep / job
    folder.mkdir(parents=True)
    saved_config(folder, "zero_shot")
    (folder / "zero_shot.json").write_text(
        json.dumps(
            {
                "reasoner": reasoner,
                "features": features,
                "seeds": [0, 1],
                "mean_auc": mean,
                "std_auc": 0.01,
                "per_seed": [mean - 0.01, mean + 0.01],
            }
        )
    )


def test_combines_rows_reasoners_columns_features(tmp_path) -> None:
    fake_job(tmp_path, "0", "l1_logistic", "all_location", 0.69)
    fake_job(tmp_path, "1", "mln", "visual", 0.70)
    fake_job(tmp_path, "2", "mln", "all_location", 0.74)
    (tmp_path / "3").mkdir()
    (tmp_path / "3" / "zero_shot.json").write_text("{ half a file")  # a job that died: skipped
    table = combine(collect(tmp_path))
    assert table["reasoners"] == ["mln", "l1_logistic"]
    assert table["features"] == ["visual", "all_location"]
    assert table["cells"]["mln"]["all_location"]["mean_auc"] == 0.74
    md = to_markdown(table)
    assert "| mln | 0.700 ± 0.010 | 0.740 ± 0.010 |" in md
    assert "| l1_logistic | — | 0.690 ± 0.010 |" in md
    CombineResults().on_multirun_end(OmegaConf.create({"hydra": {"sweep": {"dir": str(tmp_path)}}}))
    assert json.loads((tmp_path / "combined.json").read_text())["cells"] == table["cells"]
    assert (
        (tmp_path / "combined.csv")
        .read_text()
        .startswith("reasoner,visual_mean,visual_std,all_location_mean,all_location_std\n")
    )
    assert (tmp_path / "combined.md").read_text() == md


def test_nothing_to_combine_writes_nothing(tmp_path) -> None:
    assert write_combined(tmp_path) is None
    CombineResults().on_multirun_end(OmegaConf.create({}))
    assert not list(tmp_path.iterdir())


def test_the_tasks_of_a_sweep_are_those_its_jobs_ran(tmp_path) -> None:
    for job, task in (("0", "detection"), ("1", "zero_shot"), ("2", "detection")):
        saved_config(tmp_path / job, task)
    (tmp_path / "3" / ".hydra").mkdir(parents=True)
    (tmp_path / "3" / ".hydra" / "config.yaml").write_text("task: [not, a, node")  # skipped
    sweep = OmegaConf.create({"task": {"name": "pipeline"}})
    assert sweep_tasks(tmp_path, sweep) == ["detection", "zero_shot"]
    assert sweep_tasks(tmp_path / "3", sweep) == ["pipeline"]  # no job saved its config


def test_each_task_combines_its_own_jobs_and_a_task_without_combine_is_left(tmp_path) -> None:
    calls: list[Path] = []

    class Tally:
        def __init__(self, config: object) -> None: ...

        def __call__(self, cfg: object, ctx: object) -> dict:
            return {}

        def combine(self, sweep_dir: Path, console: object) -> dict:
            calls.append(sweep_dir)
            return {"jobs": 2}

    class Plugin:
        @hookimpl
        def register_tasks(self, register: Register) -> None:
            register("tally", Tally, Empty)

    registries = load_registries(
        get_plugin_manager([graspaff.builtin, Plugin()], entry_points=False)
    )
    fake_job(tmp_path, "0", "mln", "visual", 0.70)
    got = combine_sweep(tmp_path, ["tally", "zero_shot", "pipeline"], registries)
    assert calls == [tmp_path] and got["tally"] == {"jobs": 2}
    assert got["zero_shot"] is not None and "pipeline" not in got
    assert (tmp_path / "combined.json").exists()
    assert not (tmp_path / "combined_robot_trials.json").exists()


@pytest.mark.slow
def test_a_small_sweep_from_the_command_line(tmp_path) -> None:
    sweep = tmp_path / "sweep"
    args = [
        sys.executable,
        "-m",
        "graspaff",
        "-m",
        "task=zero_shot",
        "+reasoner=l1_logistic,decision_tree",
        "features=visual,categorical",
        "seeds=[0]",
        "dataset.name=embedded",
        "dataset.n_worlds=200",
        f"hydra.sweep.dir={sweep}",
    ]
    done = subprocess.run(args, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    table = json.loads((sweep / "combined.json").read_text())
    assert table["reasoners"] == ["decision_tree", "l1_logistic"]
    assert table["features"] == ["visual", "categorical"]
    assert len(list(sweep.glob("*/zero_shot.json"))) == 4
    assert "zero-shot ROC AUC" in done.stdout
    assert (sweep / "combined.md").read_text().count("\n") == 4
