"""Out-of-range and misspelt settings: each is refused with the field's name and what it
expects, before any work."""

from __future__ import annotations

from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from rich.console import Console

import graspaff.builtin
from graspaff.cli import check_overrides, config_dir, run_task
from graspaff.config import store_configs
from graspaff.plugins import get_plugin_manager, load_registries
from graspaff.registry import GraspaffError

REGISTRIES = load_registries(get_plugin_manager([graspaff.builtin], entry_points=False))
BASE = ["task=query", "dataset.name=embedded", "dataset.n_worlds=50"]


def run(tmp_path: Path, *overrides: str) -> dict:
    """What the ``graspaff`` command does with ``overrides``, in process."""
    check_overrides(list(overrides), REGISTRIES)
    store_configs(REGISTRIES)
    with initialize_config_dir(str(config_dir()), version_base="1.3"):
        cfg = compose("config", overrides=[*BASE, *overrides])
    return run_task(cfg, REGISTRIES, tmp_path, Console(quiet=True))


BAD = [
    (["dataset.noise=2"], r"dataset.noise=2.0: expected a share from 0 to 1"),
    (["dataset.noise=nan"], r"dataset.noise=nan: expected a share from 0 to 1"),
    (["dataset.noise=-0.1"], r"dataset.noise=-0.1"),
    (["dataset.n_worlds=0"], r"dataset.n_worlds=0: expected a whole number of at least 1"),
    (["dataset.seed=-3"], r"dataset.seed=-3: expected a seed of 0 or more"),
    (["seed=-1"], r"seed=-1: expected a seed of 0 or more"),
    (["seeds=[0,-2]"], r"seeds=\[0, -2\]"),
    (["tries.max=0"], r"tries.max=0: expected a whole number of at least 1"),
    (["tries.per_region=0"], r"tries.per_region=0: expected a whole number of at least 1"),
    (["affordance=to_fly"], r"affordance='to_fly': expected one of \['to_clean'"),
    (["features.attributes=[colour]"], r"features.attributes=\['colour'\].*unknown: \['colour'\]"),
    (["features.attributes=[]"], r"features.attributes=\[\]: expected distinct attributes"),
    (["features.attributes=[shape,shape]"], r"features.attributes=\['shape', 'shape'\]"),
    (["object=teapot"], r"unknown object 'teapot'; available: ball"),
    (["+reasoner=l1_logistic", "reasoner.C=-1"], r"reasoner.C must be a positive number, got -1"),
    (["+reasoner=l1_logistic", "reasoner.C=inf"], r"reasoner.C must be a positive number"),
    (["+reasoner=l1_logistic", "reasoner.max_iter=0"], r"reasoner.max_iter must be at least 1"),
    (["+reasoner=svm_kb", "reasoner.C=0"], r"svm_kb: reasoner.C must be a positive number"),
    (["+reasoner=decision_tree", "reasoner.criterion=gni"], r"reasoner.criterion must be gini"),
    (["+reasoner=decision_tree", "reasoner.max_depth=0"], r"reasoner.max_depth must be at least"),
    (["+reasoner=mln", "reasoner.prior_sigma=0"], r"prior_sigma"),
    (["+reasoner=mln", "reasoner.soft_evidence=soft"], r"soft_evidence must be jeffrey"),
    (["+reasoner=mln", "reasoner.sigmaa=1"], r"reasoner.sigmaa: reasoner 'mln' has no field"),
    (["reasoner.sigmaa=1"], r"its fields are: prior_sigma.*did you mean"),
    (["+reasoner=l1_logistic", "reasoner.prior_sigma=1"], r"'l1_logistic' has no field"),
    (["task=detection", "select.pick=both"], r"select.pick: 'both'; expected one of"),
    (["task=detection", "select.min_probability=2"], r"select.min_probability: 2.0; expected"),
    (["select.pik=task"], r"select.pik: select 'best' has no field 'pik'.*did you mean 'pick'"),
    (["+reasoner=mnl"], r"unknown reasoner 'mnl'.*did you mean 'mln'\?"),
    (["select=bset"], r"unknown select 'bset'.*did you mean 'best'\?"),
    (["task=query", "task.top_k=0"], r"task.top_k must be at least 1"),
    (["task=query", "task.shap=cube"], r"task 'query' has no field 'shap'.*did you mean 'shape'"),
    (["task=robot_trials", "task.per_class=0"], r"task.per_class must be at least 1"),
    (["task=robot_trials", "task.classes=[teapot]"], r"task.classes: 'teapot' is not a"),
    (["task=robot_trials", "task.scenes=[moon]"], r"task.scenes: unknown scene 'moon'"),
    (["task=robot_trials", "task.shard=3", "task.num_shards=3"], r"shard"),
    (["task=robot_trials", "task.per_clas=3"], r"task 'robot_trials' has no field 'per_clas'"),
    (["task=zero_shot", "seeds=[]"], r"zero_shot: seeds is empty"),
    (["task=zero_shot", "task.test_fraction=1.5"], r"test_fraction must lie in \(0, 1\)"),
    (["dataset.path=/nowhere/at/all"], r"/nowhere/at/all: no such file or folder"),
    (["task=detection", "dataset.path=/nowhere"], r"learns from the embedded catalogue"),
    (["task=detection", "task.labels=cnn"], r"task.labels='cnn' is not supported"),
    (["task=detection", "task.protocol=[seen]"], r"task.protocol: task 'detection' has no field"),
]


@pytest.mark.parametrize(("overrides", "message"), BAD, ids=[" ".join(o) for o, _ in BAD])
def test_a_bad_setting_names_its_field(tmp_path: Path, overrides: list[str], message: str) -> None:
    with pytest.raises(GraspaffError, match=message):
        run(tmp_path, *overrides)
    assert not (tmp_path / "query.json").exists()


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"\x89PNG\r\n\x1a\n\x00", r"bad.db: byte 0 is not UTF-8"),
        (b"// no worlds here\n", r"bad.db: holds no worlds"),
        (b"hasShape(x,cube\n", r"bad.db:1: expected an atom"),
    ],
)
def test_a_bad_dataset_path_is_named(tmp_path: Path, content: bytes, message: str) -> None:
    (tmp_path / "bad.db").write_bytes(content)
    with pytest.raises(GraspaffError, match=message):
        run(tmp_path, f"dataset.path={tmp_path / 'bad.db'}")


def test_the_good_settings_run(tmp_path: Path) -> None:
    result = run(tmp_path, "task=query", "+reasoner=l1_logistic", "dataset.noise=0", "task.top_k=3")
    assert result["ranked"]
