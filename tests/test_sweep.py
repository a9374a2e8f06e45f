"""The multirun callback that combines the zero-shot jobs into one table."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from graspaff.sweep import CombineResults, collect, combine, to_markdown, write_combined


def fake_job(sweep: Path, job: str, reasoner: str, features: str, mean: float) -> None:
    folder = sweep / job
    folder.mkdir(parents=True)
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
