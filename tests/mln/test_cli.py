from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from graspaff.mln.cli import main

MLN_TEXT = (
    "person = {A, B}\nsmokes(person)\ncancer(person)\n0 smokes(?x) => cancer(?x)\n0 smokes(?x)\n"
)
DB_TEXT = "smokes(A)\ncancer(A)\n---\ncancer(B)\n"


def test_learn_then_query(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "t.mln").write_text(MLN_TEXT)
    (tmp_path / "t.db").write_text(DB_TEXT)
    (tmp_path / "e.db").write_text("smokes(A)\n")
    out = tmp_path / "learnt.mln"
    assert (
        main(
            [
                "learn",
                "--mln",
                str(tmp_path / "t.mln"),
                "--db",
                str(tmp_path / "t.db"),
                "-o",
                str(out),
                "--prior-sigma",
                "2",
            ]
        )
        == 0
    )
    assert "smokes(?x) => cancer(?x)" in out.read_text()
    args = [
        "query",
        "--mln",
        str(out),
        "--db",
        str(tmp_path / "e.db"),
        "--queries",
        "cancer,smokes(?x) ^ cancer(?x)",
        "--json",
    ]
    assert main(args) == 0
    results = json.loads(capsys.readouterr().out)["results"]
    assert set(results) == {
        "cancer(A)",
        "cancer(B)",
        "smokes(A) ^ cancer(A)",
        "smokes(B) ^ cancer(B)",
    }
    assert main([*args[:-1], "--method", "gibbs", "--seed", "3", "--samples", "200"]) == 0


def test_errors_exit_2_with_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "bad.mln").write_text("p(dom)\n0.5 p(?x) ^\n")
    (tmp_path / "e.db").write_text("p(A)\n")
    assert (
        main(
            [
                "query",
                "--mln",
                str(tmp_path / "bad.mln"),
                "--db",
                str(tmp_path / "e.db"),
                "--queries",
                "p",
            ]
        )
        == 2
    )
    err = capsys.readouterr().err.strip()
    assert "bad.mln:2" in err and "\n" not in err
    assert (
        main(
            [
                "query",
                "--mln",
                str(tmp_path / "missing.mln"),
                "--db",
                str(tmp_path / "e.db"),
                "--queries",
                "p",
            ]
        )
        == 2
    )


def test_module_entry_point(tmp_path: Path) -> None:
    (tmp_path / "t.mln").write_text(MLN_TEXT)
    (tmp_path / "e.db").write_text("smokes(A)\n")
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "graspaff.mln",
            "query",
            "--mln",
            str(tmp_path / "t.mln"),
            "--db",
            str(tmp_path / "e.db"),
            "--queries",
            "cancer",
            "--json",
        ],
        capture_output=True,
        text=True,
        check=False,
        cwd=Path(__file__).resolve().parents[2],
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["results"]["cancer(A)"] == pytest.approx(0.5)
