from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from graspaff.data import (
    DatasetError,
    format_worlds,
    import_dataset,
    parse_worlds,
    read_worlds,
    resolve_worlds,
    split_by_signature,
)
from graspaff.data.cli import main as data_main


def test_authors_worlds_load_and_round_trip(ardon2019: Path) -> None:
    worlds = read_worlds(ardon2019 / "data.txt")
    assert len(worlds) == 703
    assert {w.region for w in worlds} == {"1", "2", "3", "3-2", "-1", "23"}
    assert parse_worlds(format_worlds(worlds)) == worlds


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("hasShape(x,cube)\nhasColour(x,red)\n", r"<worlds>:2: unknown predicate 'hasColour'"),
        ("hasShape(x,cube\n", r"<worlds>:1: expected an atom"),
        ("hasShape(x,cube)\nhasShape(x,sphere)\n", r"<worlds>:2: second hasShape"),
        ("hasShape(x,cube)\n---\n", r"<worlds>:1-2: world lacks hasMaterial"),
    ],
)
def test_malformed_worlds_name_the_line(text: str, message: str) -> None:
    with pytest.raises(DatasetError, match=message):
        parse_worlds(text)


def test_signature_split_keeps_test_signatures_unseen(ardon2019: Path) -> None:
    worlds = read_worlds(ardon2019 / "data.txt")
    for seed in range(5):
        train, test = split_by_signature(worlds, 0.3, seed)
        assert sorted(train + test) == list(range(len(worlds)))
        assert not {worlds[i].signature() for i in train} & {worlds[i].signature() for i in test}
        n_sigs = len({w.signature() for w in worlds})
        assert len({worlds[i].signature() for i in test}) == round(0.3 * n_sigs + 0.4999)


def test_import_checks_checksums_and_is_found_by_auto(
    ardon2019: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("GRASPAFF_DATA", str(tmp_path / "home"))
    worlds, source = resolve_worlds("auto")
    assert source.startswith("embedded")
    assert data_main(["import", str(ardon2019)]) == 0
    worlds, source = resolve_worlds("auto")
    assert len(worlds) == 703 and source.endswith("ardon2019")

    corrupt = tmp_path / "corrupt"
    shutil.copytree(ardon2019, corrupt)
    (corrupt / "data.txt").write_text((ardon2019 / "data.txt").read_text()[:-40])
    with pytest.raises(DatasetError, match=r"data.txt: checksum .* does not match"):
        import_dataset(corrupt, "broken", home=tmp_path / "home")
    assert not (tmp_path / "home" / "datasets" / "broken").exists()


def test_named_dataset_that_is_not_imported(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("GRASPAFF_DATA", str(tmp_path))
    with pytest.raises(DatasetError, match="graspaff-data import"):
        resolve_worlds("mine")


def test_embedded_worlds_written_by_the_cli_read_back(tmp_path: Path) -> None:
    out = tmp_path / "worlds.db"
    assert data_main(["embedded", "-o", str(out), "-n", "50"]) == 0
    assert len(read_worlds(out)) == 50
