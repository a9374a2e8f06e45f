"""The tasks through graspaff's own config composition, with only the built-ins and this
plugin loaded (so a half-installed neighbour plugin cannot break these tests)."""

import json
from pathlib import Path

import pytest

pytestmark = pytest.mark.sim


def compose(overrides: list[str]) -> tuple:
    """The run's config and registries, as the ``graspaff`` command composes them."""
    pytest.importorskip("graspaff_sapien.objects")
    import graspaff_perception.plugin
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.core.config_store import ConfigStore
    from hydra.core.global_hydra import GlobalHydra

    import graspaff.builtin
    from graspaff.cli import config_dir
    from graspaff.config import store_configs
    from graspaff.plugins import get_plugin_manager, load_registries

    pm = get_plugin_manager([graspaff.builtin, graspaff_perception.plugin], entry_points=False)
    registries = load_registries(pm)
    store_configs(registries, ConfigStore.instance())
    GlobalHydra.instance().clear()
    with initialize_config_dir(str(config_dir()), version_base="1.3"):
        return hydra_compose("config", overrides=overrides), registries


def run(overrides: list[str], out: Path) -> dict:
    from rich.console import Console

    from graspaff.cli import run_task

    cfg, registries = compose(overrides)
    return run_task(cfg, registries, out, Console(quiet=True))


def test_eval_perception_writes_json_and_figures(tmp_path: Path) -> None:
    result = run(
        [
            "task=eval_perception",
            "task.seed=3",
            "task.n_images=2",
            "task.n_figure=1",
            "task.reasoner_labels=false",
        ],
        tmp_path,
    )
    saved = json.loads((tmp_path / "perception_eval.json").read_text())
    assert saved["n_images"] == 2 and saved["seed"] == 3
    assert set(saved["attribute_accuracy"]) == {
        "shape",
        "material",
        "texture",
        "category",
        "location",
    }
    assert set(saved["hausdorff"]) == {"cubic", "cylindrical", "irregular", "spherical"}
    for context, views in saved["hausdorff_views"].items():
        assert len(views) == saved["n_views_per_context"][context]
        ci = saved["hausdorff_ci95"][context]
        if views:  # one view a context here: its interval is the view's value
            assert saved["hausdorff"][context] == pytest.approx(sum(views) / len(views))
            assert ci[0] <= saved["hausdorff"][context] <= ci[1]
        else:
            assert ci is None and saved["hausdorff"][context] is None
    assert sum(map(len, saved["hausdorff_views"].values())) == 2
    assert result["mean_accuracy"] == saved["mean_accuracy"]
    assert (tmp_path / "confusion.png").stat().st_size > 1000
    assert (tmp_path / "regions_figure.png").stat().st_size > 1000


def test_eval_perception_with_the_oracle(tmp_path: Path) -> None:
    result = run(
        ["task=eval_perception", "perception=oracle", "task.n_images=1", "task.n_figure=0"],
        tmp_path,
    )
    assert result["mean_accuracy"] == 1.0


def test_eval_rejects_unknown_task_keys(tmp_path: Path) -> None:
    from hydra.errors import ConfigCompositionException

    with pytest.raises(ConfigCompositionException, match="n_imgs"):
        run(["task=eval_perception", "task.n_imgs=3"], tmp_path)


def test_train_refuses_refiner_seeds_that_reach_the_context_models(tmp_path: Path) -> None:
    from graspaff.registry import ConfigError

    with pytest.raises(ConfigError, match="refine_instances=150"):
        run(["task=train_perception", "task.refine_instances=150", "task.cnn=false"], tmp_path)


def test_train_refuses_a_new_svm_under_the_refiner_in_use(tmp_path: Path) -> None:
    from graspaff.registry import ConfigError

    with pytest.raises(ConfigError, match=r"task\.regions=false"):
        run(["task=train_perception", "task.refine=false", "task.cnn=false"], tmp_path)


def test_train_names_the_kept_models_that_are_missing(tmp_path: Path) -> None:
    from graspaff.registry import ConfigError

    (tmp_path / "set").mkdir()
    (tmp_path / "set" / "regions_svm.npz").write_bytes(b"")
    context_alone = ["task=train_perception", "task.regions=false", "task.refine=false"]
    with pytest.raises(ConfigError, match=r"task\.keep_from: no regions_refine\.npz in .*set"):
        run([*context_alone, "task.cnn=false", f"task.keep_from={tmp_path / 'set'}"], tmp_path)
    (tmp_path / "empty").mkdir()
    with pytest.raises(ConfigError, match=r"no regions_svm\.npz in .*empty"):
        run(
            ["task=train_perception", "task.regions=false", f"task.keep_from={tmp_path}/empty"],
            tmp_path,
        )


def test_training_writes_into_the_run_dir_unless_told_otherwise(tmp_path: Path) -> None:
    from graspaff_perception import cnn
    from graspaff_perception.tasks import TrainPerceptionConfig, model_folders

    out, kept = model_folders(TrainPerceptionConfig(), tmp_path)
    assert out == tmp_path / "models" and kept == cnn.MODEL_DIR
    out, kept = model_folders(TrainPerceptionConfig(output="/x", keep_from="/y"), tmp_path)
    assert (out, kept) == (Path("/x"), Path("/y"))


@pytest.mark.slow
def test_the_training_command_twice_gives_the_same_models(tmp_path: Path, monkeypatch) -> None:
    """The training command is deterministic: every model it writes (the SVM, the refiner,
    the context model, the CNN and its card) comes out the same again, rendering included
    (each run has its own dataset cache), so the shipped files can be checked by retraining."""
    import numpy as np
    import torch

    small = [
        "task=train_perception",
        "task.region_instances=1",
        "task.refine_instances=1",
        "task.refine_points=3000",
        "task.refine_members=2",
        "task.context_instances=1",
        "task.context_rounds=5",
        "task.context_depth=4",
        "task.n_episodes=30",
        "task.views=1",
        "task.test_episodes=6",
        "task.epochs=1",
    ]
    outs = []
    for k in (1, 2):
        monkeypatch.setenv("GRASPAFF_CACHE", str(tmp_path / f"cache{k}"))
        outs.append(tmp_path / f"models{k}")
        run([*small, f"task.output={outs[-1]}"], tmp_path / f"run{k}")
    a, b = outs
    for name in ("regions_svm.npz", "regions_refine.npz", "regions_context.npz"):
        with (
            np.load(a / name, allow_pickle=False) as fa,
            np.load(b / name, allow_pickle=False) as fb,
        ):
            assert sorted(fa.files) == sorted(fb.files), name
            for key in fa.files:
                assert np.array_equal(fa[key], fb[key]), f"{name}: {key}"
    wa = torch.load(a / "cnn.pt", weights_only=True)
    wb = torch.load(b / "cnn.pt", weights_only=True)
    assert wa.keys() == wb.keys()
    for key in wa:
        assert torch.equal(wa[key], wb[key]), f"cnn.pt: {key}"
    card_a, card_b = (json.loads((d / "cnn.json").read_text()) for d in outs)
    from graspaff_perception.train_cnn import DATA_VERSION

    assert card_a["data_version"] == DATA_VERSION  # which rendered frames it learnt from
    for card in (card_a, card_b):  # when and how long: the run's, not the model's
        del card["created"], card["train_seconds"]
    assert card_a == card_b


def test_no_mask_gives_the_crop_the_regions_segmentation() -> None:
    """experiment=no_mask: the CNN's crop segments with the run's regions config, overrides
    included, so a sweep over regions.* moves both."""
    cfg, registries = compose(["experiment=no_mask", "regions.segment.group_gap_m=0.02"])
    cnn = registries["perception"].build(cfg.perception)
    segment = cnn.segmentation.segment
    assert segment.group_gap_m == 0.02 and not segment.use_sim_mask
    assert registries["regions"].build(cfg.regions).config.segment.group_gap_m == 0.02


def test_eval_perception_without_the_mask(tmp_path: Path) -> None:
    """``experiment=no_mask``: the crop and the regions from the target found in the cloud,
    near what the mask gives on the same two views."""
    common = ["task=eval_perception", "task.seed=3", "task.n_images=2", "task.n_figure=0"]
    masked = run([*common, "task.reasoner_labels=false"], tmp_path / "mask")
    found = run(["experiment=no_mask", *common, "task.reasoner_labels=false"], tmp_path / "cloud")
    assert found["failures"] == {}
    assert found["attribute_accuracy"] == masked["attribute_accuracy"]
    for context, d in masked["hausdorff"].items():
        if d is not None:
            assert found["hausdorff"][context] < d + 0.02, context
