"""Result files: atomic, with the umask's permissions, and no temporaries left behind."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest
from matplotlib.figure import Figure

from graspaff.figures import save_atomic
from graspaff.files import atomic_path, file_mode, remove_stale_temporaries, write_atomic


def test_results_get_the_umasks_mode(tmp_path: Path) -> None:
    old = os.umask(0o027)
    try:
        write_atomic(tmp_path / "r.json", "{}")
        fig = Figure(figsize=(1, 1))
        fig.subplots().plot([0, 1])
        save_atomic(fig, tmp_path / "f.png")
        for name in ("r.json", "f.png"):
            assert (tmp_path / name).stat().st_mode & 0o777 == 0o640
        assert file_mode() == 0o640
    finally:
        os.umask(old)
    assert (tmp_path / "f.png").read_bytes()[:4] == b"\x89PNG"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.png", "r.json"]


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path: Path) -> None:
    write_atomic(tmp_path / "r.json", "old")
    with pytest.raises(RuntimeError), atomic_path(tmp_path / "r.json") as tmp:
        tmp.write_text("half")
        raise RuntimeError("killed")
    assert (tmp_path / "r.json").read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"]


def test_only_stale_temporaries_are_removed(tmp_path: Path) -> None:
    stale, live, result = tmp_path / ".t.json.a.tmp", tmp_path / ".t.json.b.tmp", tmp_path / "x"
    for p in (stale, live, result):
        p.write_text("")
    hour_ago = time.time() - 3600
    os.utime(stale, (hour_ago, hour_ago))
    assert remove_stale_temporaries(tmp_path) == [stale]
    assert live.exists() and result.exists() and not stale.exists()
