import json

import pytest
from graspaff_perception.compare_regions import compare, main, parse_variant
from graspaff_perception.patches import PatchesConfig


def test_variants_parse_into_typed_configs() -> None:
    name, config = parse_variant(
        "loose=/tmp/r.npz:component_max_confidence=0.9,component_min_main=0"
    )
    assert name == "loose" and config.refiner == "/tmp/r.npz"
    assert config.component_max_confidence == 0.9 and config.component_min_main == 0
    assert parse_variant("shipped=") == ("shipped", PatchesConfig())
    assert parse_variant("raw=:clean_components=false")[1].clean_components is False
    alone = parse_variant("alone=:more_sets=,draws=1")[1]
    assert alone.more_sets == [] and alone.draws == 1
    assert parse_variant("two=:more_sets=a+/tmp/b,draws=3")[1].more_sets == ["a", "/tmp/b"]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("no-equals", "expected NAME=REFINER"),
        ("x=:no_such_field=1", "not FIELD=VALUE with a PatchesConfig field"),
        ("x=:component_min_main=1.5", "component_min_main expects int, got '1.5'"),
        ("x=:clean_components=maybe", "clean_components expects bool"),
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
    assert (
        main(["a=", "b=", "raw=:clean_components=false", "--n-images", "2", "--json", str(out)])
        == 0
    )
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
