"""Pooling eval runs (``python -m graspaff_perception.pool``) and the bootstrap interval."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from graspaff_perception.metrics import bootstrap_ci
from graspaff_perception.pool import PoolError, eval_files, main, pool, read_eval


def test_bootstrap_interval_of_equal_values_is_the_value() -> None:
    assert bootstrap_ci([0.02] * 7, np.random.default_rng(0)) == pytest.approx((0.02, 0.02))
    assert bootstrap_ci([], np.random.default_rng(0)) is None


def test_bootstrap_interval_covers_the_true_mean_about_as_often_as_it_says() -> None:
    """Exponential samples of 60 (skewed, as per-view d_h are): the 95 % interval holds the
    true mean in about 95 % of 400 seeded draws, a 90 % interval less often (percentile
    intervals run somewhat short on skewed data: 93.5 % and 87.5 % with this seed)."""
    rng = np.random.default_rng(12)
    hits95 = hits90 = 0
    for _ in range(400):
        x = rng.exponential(0.01, size=60)
        lo, hi = bootstrap_ci(x, rng, n_boot=1000)
        lo90, hi90 = bootstrap_ci(x, rng, n_boot=1000, level=0.90)
        hits95 += lo <= 0.01 <= hi
        hits90 += lo90 <= 0.01 <= hi90
    assert 0.89 <= hits95 / 400 <= 0.98
    assert 0.83 <= hits90 / 400 < hits95 / 400


def _result(seed: int, views: dict[str, list[float]], regions: str = "patches") -> dict:
    return {
        "seed": seed,
        "perception": "cnn",
        "regions": regions,
        "hausdorff_views": {
            c: views.get(c, []) for c in ("cubic", "cylindrical", "irregular", "spherical")
        },
    }


def test_pool_takes_every_view_of_every_seed(tmp_path: Path) -> None:
    a = _result(0, {"cubic": [0.004, 0.006], "spherical": [0.05]})
    b = _result(1, {"cubic": [0.02], "spherical": [0.04, 0.06]})
    got = pool([(tmp_path / "a", a), (tmp_path / "b", b)], np.random.default_rng(0))
    g = got["cnn/patches"]
    assert g["seeds"] == [0, 1]
    cubic = g["contexts"]["cubic"]
    assert cubic["n_views"] == 3 and cubic["mean"] == pytest.approx(0.01)
    assert cubic["per_seed"] == {"0": pytest.approx(0.005), "1": pytest.approx(0.02)}
    assert cubic["ci95"][0] <= 0.01 <= cubic["ci95"][1] and cubic["verdict"] == "undecided"
    assert g["contexts"]["spherical"]["verdict"] == "not met"  # every view over 0.03
    assert g["contexts"]["irregular"] == {
        "n_views": 0,
        "mean": None,
        "ci95": None,
        "paper": 0.12,
        "verdict": "no views",
        "per_seed": {},
    }
    low = pool(
        [(tmp_path / "a", _result(0, {"irregular": [0.01, 0.02]}))], np.random.default_rng(0)
    )
    assert low["cnn/patches"]["contexts"]["irregular"]["verdict"] == "met"


def test_pool_keeps_stage_variants_apart_and_refuses_a_seed_twice(tmp_path: Path) -> None:
    runs = [
        (tmp_path / "m/0", _result(0, {"cubic": [0.01]})),
        (tmp_path / "o/0", _result(0, {"cubic": [0.0]}, regions="oracle")),
    ]
    assert set(pool(runs, np.random.default_rng(0))) == {"cnn/patches", "cnn/oracle"}
    with pytest.raises(PoolError, match=r"m/0 and .*m/1 are both task\.seed=0 of cnn/patches"):
        pool([*runs, (tmp_path / "m/1", _result(0, {"cubic": [0.02]}))], np.random.default_rng(0))


def test_unpoolable_files_are_named_with_the_field(tmp_path: Path) -> None:
    old = tmp_path / "old.json"
    old.write_text(json.dumps({"seed": 0, "hausdorff": {"cubic": 0.01}}))
    with pytest.raises(PoolError, match=r"old\.json: field 'hausdorff_views' missing"):
        read_eval(old)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(_result(0, {"cubic": [0.01, "x"]})))
    with pytest.raises(PoolError, match=r"bad\.json: field 'hausdorff_views\.cubic'"):
        read_eval(bad)
    (tmp_path / "list.json").write_text("[1, 2]")
    with pytest.raises(PoolError, match=r"list\.json: expected a JSON object .*got list"):
        read_eval(tmp_path / "list.json")
    (tmp_path / "noseed.json").write_text(json.dumps({"hausdorff_views": {}}))
    with pytest.raises(PoolError, match=r"noseed\.json: field 'seed' missing or not an integer"):
        read_eval(tmp_path / "noseed.json")
    (tmp_path / "cut.json").write_text('{"seed": 0, ')
    with pytest.raises(PoolError, match=r"cut\.json: not readable as JSON"):
        read_eval(tmp_path / "cut.json")
    (tmp_path / "empty").mkdir()
    with pytest.raises(PoolError, match=r"no perception_eval\.json under .*empty"):
        eval_files([tmp_path / "empty"])


def test_the_command_pools_a_sweep_folder(tmp_path: Path, capsys) -> None:
    for seed in (0, 1):
        job = tmp_path / "sweep" / str(seed)
        job.mkdir(parents=True)
        (job / "perception_eval.json").write_text(
            json.dumps(_result(seed, {"cubic": [0.005 * (seed + 1)]}))
        )
    out = tmp_path / "pooled.json"
    assert main([str(tmp_path / "sweep"), "--json", str(out), "--boot", "200"]) == 0
    saved = json.loads(out.read_text())
    assert saved["cnn/patches"]["contexts"]["cubic"]["mean"] == pytest.approx(0.0075)
    assert "cnn/patches: pooled 3-D d_h, eval seeds 0, 1" in capsys.readouterr().out
    assert main([str(tmp_path / "nowhere")]) == 2
    assert "nowhere: no such file or folder" in capsys.readouterr().err
    assert main([str(tmp_path / "sweep"), "--boot", "0"]) == 2
    assert "--boot must be at least 1, got 0" in capsys.readouterr().err
