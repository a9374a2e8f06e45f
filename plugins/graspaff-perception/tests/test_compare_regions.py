import json

import pytest
from graspaff_perception.compare_regions import compare, main, parse_variant
from graspaff_perception.patches import PatchesConfig


def test_variants_parse_into_typed_configs() -> None:
    name, config = parse_variant(
        "loose=/tmp/r.npz:cleanup.component_max_confidence=0.9,cleanup.component_min_main=0"
    )
    assert name == "loose" and config.models.refiner == "/tmp/r.npz"
    cleanup = config.cleanup
    assert cleanup.component_max_confidence == 0.9 and cleanup.component_min_main == 0
    assert parse_variant("shipped=") == ("shipped", PatchesConfig())
    assert parse_variant("raw=:cleanup.clean_components=false")[1].cleanup.clean_components is False
    alone = parse_variant("alone=:models.more_sets=,models.draws=1")[1].models
    assert alone.more_sets == [] and alone.draws == 1
    two = parse_variant("two=:models.more_sets=a+/tmp/b,models.draws=3,seed=4")[1]
    assert two.models.more_sets == ["a", "/tmp/b"] and two.seed == 4
    assert PatchesConfig().models.more_sets == ["regions_seed1000"]  # the default left alone


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("no-equals", "expected NAME=REFINER"),
        ("x=:no_such_field=1", "not KEY=VALUE with a PatchesConfig key"),
        ("x=:component_min_main=0", "not KEY=VALUE with a PatchesConfig key"),
        ("x=:cleanup=1", "not KEY=VALUE with a PatchesConfig key"),
        ("x=:cleanup.component_min_main=1.5", "component_min_main expects int, got '1.5'"),
        ("x=:cleanup.clean_components=maybe", "clean_components expects bool"),
    ],
)
def test_bad_variants_name_the_field_and_what_was_expected(text: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        parse_variant(text)


def test_a_missing_refiner_is_reported_before_any_rendering(tmp_path, capsys) -> None:
    with pytest.raises(SystemExit):
        main([f"gone={tmp_path / 'none.npz'}", "--n-images", "1"])
    assert "variant gone: no region refiner at" in capsys.readouterr().err


@pytest.mark.sim
def test_identical_variants_score_alike_on_the_same_frames(tmp_path) -> None:
    pytest.importorskip("graspaff_sapien.scenes")
    out = tmp_path / "cmp.json"
    raw = "raw=:cleanup.clean_components=false"
    assert main(["a=", "b=", raw, "--n-images", "2", "--json", str(out)]) == 0
    got = json.loads(out.read_text())
    a, b = got["variants"]["a"], got["variants"]["b"]
    assert a == b  # the same frames and the same config: the same figures, whatever they are
    assert sum(len(v) for v in a["per_class"].values()) == 2  # one view per frame
    views = [d for v in a["per_class"].values() for d in v]
    assert all(0.0 <= d <= 1.0 for d in views) and 0.0 <= a["sum"] <= 4.0
    assert got["plan_seed"] == 7 and got["n_images"] == 2
    direct = compare([parse_variant("a=")], 7, 30_000, 2)
    assert direct["a"]["hausdorff"] == a["hausdorff"]


def test_run_regions_gives_diagnostics_only_where_the_stage_has_them() -> None:
    from graspaff_perception.tasks import eval_set, run_regions

    from graspaff.types import NoResult

    none = NoResult("regionsFromCloud", "no object")

    class Plain:
        def __call__(self, frame: object) -> NoResult:
            return none

    class WithRun(Plain):
        def run(self, frame: object) -> tuple[NoResult, dict[str, int]]:
            return none, {"patches": 3}

    assert run_regions(Plain(), None) == (none, {})  # type: ignore[arg-type]
    assert run_regions(WithRun(), None) == (none, {"patches": 3})  # type: ignore[arg-type]
    assert eval_set(0) == (500, 20_000) and eval_set(2) == (502, 22_000)
