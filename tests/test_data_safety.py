"""Hostile dataset imports and tampered stored data: each ends in a clear error that names the
file or the name, and the data home is byte-identical afterwards."""

from __future__ import annotations

import hashlib
import os
import re
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

from graspaff.data import (
    DATASET_FILES,
    DatasetError,
    import_dataset,
    resolve_worlds,
    stored_dataset,
    uses_embedded,
)
from graspaff.data.cli import main as data_main

WORLD = (
    "hasShape(x,cylinder)\nhasMaterial(x,ceramic)\nhasTexture(x,smooth)\nisA(x,mug)\n"
    "canBeFound(x,kitchen)\nhasAffordance(x,to_pour)\ngraspRegion(x,1)\n"
)


def write_dataset(folder: Path, files: dict[str, bytes] | None = None) -> Path:
    """A small valid dataset in ``folder`` (``files`` replaces or adds files), with its sums."""
    folder.mkdir(parents=True, exist_ok=True)
    contents = {f: b"// placeholder\n" for f in DATASET_FILES}
    contents["data.txt"] = (WORLD + "---\n" + WORLD).encode()
    contents.update(files or {})
    for fname, data in contents.items():
        (folder / fname).write_bytes(data)
    sums = "".join(f"{hashlib.sha256(d).hexdigest()}  {f}\n" for f, d in contents.items())
    (folder / "SHA256SUMS").write_text(sums)
    return folder


def snapshot(root: Path) -> dict[str, object]:
    """Every file's bytes and every folder under ``root``, hidden ones included."""
    tree: dict[str, object] = {}
    for dirpath, dirnames, filenames in os.walk(root):
        rel = os.path.relpath(dirpath, root)
        tree[rel + "/"] = sorted(dirnames)
        for fname in filenames:
            tree[os.path.join(rel, fname)] = Path(dirpath, fname).read_bytes()
    return tree


@pytest.fixture
def home(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A data home holding one imported dataset, 'ardon2019', and an unrelated file."""
    home = tmp_path / "home"
    monkeypatch.setenv("GRASPAFF_DATA", str(home))
    import_dataset(write_dataset(tmp_path / "good"), "ardon2019", home=home)
    (home / "notes.txt").write_text("the user's own file\n")
    return home


BAD_NAMES = [
    "",
    ".",
    "..",
    "../..",
    "/",
    "/tmp/x",
    "a/b",
    "..hidden",
    ".x",
    "-rf",
    "x y",
    "1abc",
    "Grüne",
    "a" * 65,
    "ardon2019/..",
    "~",
    "$HOME",
    "x\ny",
    "*",
]


@pytest.mark.parametrize("name", BAD_NAMES)
def test_a_name_that_is_not_a_plain_identifier_touches_nothing(
    home: Path, tmp_path: Path, name: str, capsys: pytest.CaptureFixture[str]
) -> None:
    before = snapshot(home.parent)
    assert data_main(["import", str(tmp_path / "good"), f"--name={name}"]) == 2
    err = capsys.readouterr().err
    assert f"dataset name {name!r} is not a plain identifier" in err
    assert "Traceback" not in err
    assert snapshot(home.parent) == before


def _sums(folder: Path) -> str:
    return (folder / "SHA256SUMS").read_text()


def _edit_sums(edit: Callable[[str], str]) -> Callable[[Path], None]:
    def apply(folder: Path) -> None:
        (folder / "SHA256SUMS").write_text(edit(_sums(folder)))

    return apply


def _drop_line(fname: str) -> Callable[[str], str]:
    return lambda text: "".join(
        line + "\n" for line in text.splitlines() if not line.endswith(f"  {fname}")
    )


def _write(fname: str, data: bytes, resum: bool = True) -> Callable[[Path], None]:
    def apply(folder: Path) -> None:
        if resum:
            write_dataset(folder, {fname: data})
        else:
            (folder / fname).write_bytes(data)

    return apply


def _remove(fname: str) -> Callable[[Path], None]:
    return lambda folder: (folder / fname).unlink()


def _replace_with_folder(fname: str) -> Callable[[Path], None]:
    def apply(folder: Path) -> None:
        (folder / fname).unlink()
        (folder / fname).mkdir()

    return apply


def _add_entry(entry: str) -> Callable[[Path], None]:
    return _edit_sums(lambda text: text + f"{'0' * 64}  {entry}\n")


BAD_SOURCES: list[tuple[str, Callable[[Path], None], str]] = [
    ("no sums", _remove("SHA256SUMS"), r"good/SHA256SUMS: missing"),
    ("empty sums", _edit_sums(lambda t: ""), r"SHA256SUMS: leaves out data.txt"),
    ("sums leave data.txt out", _edit_sums(_drop_line("data.txt")), r"leaves out data.txt"),
    ("sums leave query.txt out", _edit_sums(_drop_line("query.txt")), r"leaves out query.txt"),
    ("entry outside the folder", _add_entry("../../etc/hostname"), r"not a file of this folder"),
    ("absolute entry", _add_entry("/etc/passwd"), r"'/etc/passwd' is not a file of this"),
    ("dot-dot entry", _add_entry(".."), r"'..' is not a file of this folder"),
    ("entry listed twice", _edit_sums(lambda t: t + t.splitlines()[0] + "\n"), r"listed twice"),
    ("garbled sums line", _edit_sums(lambda t: t + "not a checksum\n"), r"SHA256SUMS:7: expected"),
    ("short digest", _edit_sums(lambda t: t + "abc  data.txt\n"), r"SHA256SUMS:7: expected"),
    ("sums not UTF-8", _write("SHA256SUMS", b"\xff\xfe\x00", resum=False), r"not UTF-8"),
    ("data.txt tampered", _write("data.txt", WORLD.encode(), resum=False), r"data.txt: checksum"),
    ("data.txt missing", _remove("data.txt"), r"good/data.txt: missing"),
    ("data.txt is a folder", _replace_with_folder("data.txt"), r"data.txt: not a regular file"),
    ("data.txt empty", _write("data.txt", b""), r"data.txt: holds no worlds"),
    ("data.txt only separators", _write("data.txt", b"---\n---\n"), r"holds no worlds"),
    ("data.txt binary", _write("data.txt", bytes(range(256))), r"data.txt: byte 128 is not UTF-8"),
    ("data.txt Latin-1", _write("data.txt", "isA(x,tasse)é".encode("latin-1")), r"not UTF-8"),
    ("data.txt UTF-16", _write("data.txt", WORLD.encode("utf-16")), r"data.txt: byte 0 is not"),
    ("data.txt malformed", _write("data.txt", b"hasShape(x,cube\n"), r"data.txt:1: expected an"),
    ("world lacks a region", _write("data.txt", WORLD[: WORLD.index("grasp")].encode()), "lacks"),
    ("listed extra file missing", _add_entry("README"), r"good/README: missing"),
]


@pytest.mark.parametrize(("case", "spoil", "message"), BAD_SOURCES, ids=[c[0] for c in BAD_SOURCES])
def test_a_bad_source_is_refused_and_the_stored_dataset_stays(
    home: Path,
    tmp_path: Path,
    case: str,
    spoil: Callable[[Path], None],
    message: str,
    capsys: pytest.CaptureFixture[str],
) -> None:
    source = tmp_path / "good"
    spoil(source)
    before = snapshot(home.parent / "home")
    assert data_main(["import", str(source)]) == 2, case
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert str(tmp_path) in err, "the error names the user's source path"
    assert ".staging" not in err and "/tmp/tmp" not in err
    assert re.search(message, err), err
    assert snapshot(home.parent / "home") == before


def test_a_missing_source_folder_is_named(home: Path, tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match=rf"{tmp_path}/nowhere/SHA256SUMS: missing"):
        import_dataset(tmp_path / "nowhere", "other", home=home)


def test_import_replaces_only_its_own_folder(home: Path, tmp_path: Path) -> None:
    write_dataset(tmp_path / "other")
    import_dataset(tmp_path / "other", "second", home=home)
    before = snapshot(home)
    three = (WORLD + "---\n") * 3
    import_dataset(write_dataset(tmp_path / "new", {"data.txt": three.encode()}), home=home)
    after = snapshot(home)
    changed = {k for k in before.keys() | after.keys() if before.get(k) != after.get(k)}
    assert changed == {"datasets/ardon2019/data.txt", "datasets/ardon2019/SHA256SUMS"}
    assert len(resolve_worlds("auto")[0]) == 3
    assert sorted(p.name for p in (home / "datasets").iterdir()) == ["ardon2019", "second"]


def test_an_import_killed_mid_swap_loses_nothing(home: Path, tmp_path: Path) -> None:
    datasets = home / "datasets"
    os.rename(datasets / "ardon2019", datasets / ".ardon2019.previous")
    (datasets / ".ardon2019.staging-dead").mkdir()
    # A reader uses the previous folder and writes nothing.
    before = snapshot(home)
    assert len(resolve_worlds("auto")[0]) == 2
    assert snapshot(home) == before
    # The next import finishes the swap and cleans what the killed one left.
    import_dataset(tmp_path / "good", home=home)
    assert sorted(p.name for p in datasets.iterdir()) == ["ardon2019"]


def test_a_stored_file_changed_after_import_is_an_error(home: Path) -> None:
    data = home / "datasets" / "ardon2019" / "data.txt"
    text = data.read_text()
    assert len(resolve_worlds("auto")[0]) == 2
    data.write_text(text[: len(text) // 2])
    with pytest.raises(DatasetError, match=r"ardon2019/data.txt: checksum .* changed after import"):
        resolve_worlds("auto")
    with pytest.raises(DatasetError, match="changed after import"):
        uses_embedded("auto")
    data.unlink()
    with pytest.raises(DatasetError, match=r"ardon2019/data.txt: missing"):
        stored_dataset("ardon2019")


def test_stored_files_keep_the_umask(home: Path) -> None:
    folder = home / "datasets" / "ardon2019"
    mask = os.umask(0)
    os.umask(mask)
    assert (folder.stat().st_mode & 0o777) == 0o777 & ~mask


@pytest.mark.parametrize(
    ("path", "message"),
    [
        ("nowhere", r"nowhere: no such file or folder"),
        ("folder", r"folder: a folder without data.txt"),
        ("binary.db", r"binary.db: byte 0 is not UTF-8"),
        ("empty.db", r"empty.db: holds no worlds"),
        ("tampered", r"tampered/data.txt: checksum"),
    ],
)
def test_a_bad_dataset_path_names_the_file(tmp_path: Path, path: str, message: str) -> None:
    (tmp_path / "folder").mkdir()
    (tmp_path / "folder" / "notes.md").write_text("not a dataset\n")
    (tmp_path / "binary.db").write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00")
    (tmp_path / "empty.db").write_text("// nothing\n")
    write_dataset(tmp_path / "tampered")
    (tmp_path / "tampered" / "data.txt").write_text(WORLD)
    with pytest.raises(DatasetError, match=message):
        resolve_worlds("auto", str(tmp_path / path))


def test_the_authors_data_imports_and_verifies(ardon2019: Path, tmp_path: Path) -> None:
    stored = import_dataset(ardon2019, home=tmp_path)
    assert sorted(p.name for p in stored.iterdir()) == sorted([*DATASET_FILES, "SHA256SUMS"])
    shutil.rmtree(tmp_path / "datasets")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["embedded", "-o", "w.db", "-n", "0"],
            "argument -n: expected a whole number of at least 1",
        ),
        (["embedded", "-o", "w.db", "--noise", "2"], "argument --noise: expected a number from 0"),
        (["embedded", "-o", "w.db", "--noise", "nan"], "argument --noise: expected a number"),
        (
            ["embedded", "-o", "w.db", "--seed", "-1"],
            "argument --seed: expected a whole number of at least 0",
        ),
        (["import"], "the following arguments are required: source"),
    ],
)
def test_bad_data_arguments_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    with pytest.raises(SystemExit) as stop:
        data_main(args)
    assert stop.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "w.db").exists()


@pytest.mark.parametrize(
    ("source", "message"),
    [
        ("file:///nowhere/at/all", r"file:///nowhere/at/all/SHA256SUMS: cannot fetch"),
        ("bogus://host/data", r"bogus://host/data/SHA256SUMS: cannot fetch"),
    ],
)
def test_an_unreachable_source_url_is_named(
    home: Path, source: str, message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    before = snapshot(home)
    assert data_main(["import", source]) == 2
    err = capsys.readouterr().err
    assert re.search(message, err) and "Traceback" not in err
    assert snapshot(home) == before
