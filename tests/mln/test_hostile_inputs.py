"""Hostile ``graspaff-mln`` inputs: each ends in exit status 2 and one line that names the file
(and line, where there is one) and what was expected; never a traceback or a silent answer."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from graspaff.mln.cli import main

MLN_TEXT = """shape = {cube, sphere}
aff = {cut, pour}
hasShape(obj, shape!)
hasAff(obj, aff!)
0 hasShape(?o, +?s) ^ hasAff(?o, +?a)
"""
DB_TEXT = "hasShape(x, cube)\nhasAff(x, cut)\n---\nhasShape(x, sphere)\nhasAff(x, pour)\n"
HEAD = "shape = {cube, sphere}\naff = {cut, pour}\nhasShape(obj, shape!)\nhasAff(obj, aff!)\n"


def weighted(weight: str) -> bytes:
    return (HEAD + f"{weight} hasShape(?o, +?s) ^ hasAff(?o, +?a)\n").encode()


MLN_CASES: list[tuple[str, bytes, str]] = [
    ("binary", b"\x89PNG\r\n\x1a\n\x00\x00", r"in.mln: byte 0 \(0x89\) is not UTF-8"),
    ("latin-1", "hasShape(obj, shape!) // café\n".encode("latin-1"), r"byte 28 \(0xe9\)"),
    ("utf-16", MLN_TEXT.encode("utf-16"), r"in.mln: byte 0 \(0xff\) is not UTF-8"),
    ("nul bytes", b"\x00" * 20, r"in.mln:1:1: expected"),
    (
        "3000 parentheses",
        (HEAD + "0 " + "(" * 3000 + "hasShape(?o,+?s)" + ")" * 3000 + "\n").encode(),
        r"in.mln:5:\d+: expected a formula nested at most 100 levels deep",
    ),
    (
        "3000 negations",
        (HEAD + "0 " + "!" * 3000 + "hasShape(?o,cube)\n").encode(),
        r"in.mln:5:\d+: expected a formula nested at most 100 levels deep",
    ),
    ("weight 1e999", weighted("1e999"), r"in.mln:5:1: expected a finite weight.*'1e999'"),
    ("weight log(0)", weighted("log(0)"), r"in.mln:5:1: expected a finite weight.*'log\(0\)'"),
    ("weight 1/0", weighted("1/0"), r"in.mln:5:1: expected a finite weight.*'1/0'"),
    ("weight nan", weighted("nan"), r"in.mln:5:1: expected a finite weight.*'nan'"),
    ("weight exp(1000)", weighted("exp(1000)"), r"expected a finite weight.*'exp\(1000\)'"),
    ("weight -1e400", weighted("-1e400"), r"expected a finite weight"),
    ("unclosed parenthesis", (HEAD + "0 (hasShape(?o,+?s)\n").encode(), r"in.mln:5:\d+:"),
    ("dangling connective", (HEAD + "0 hasShape(?o,+?s) ^\n").encode(), r"in.mln:5:\d+:"),
    ("undeclared predicate", (HEAD + "0 colour(?o,+?c)\n").encode(), r"in.mln:5:1: expected a"),
    ("wrong arity", (HEAD + "0 hasShape(?o)\n").encode(), r"in.mln:5:1: expected 2 arguments"),
    ("unknown directive", (HEAD + "#define x\n").encode(), r"in.mln:5:1: expected #unique"),
    ("weight and dot", (HEAD + "1.5 hasShape(?o,cube).\n").encode(), r"not both"),
    ("stray token", (HEAD + "0 hasShape(?o,cube) @\n").encode(), r"in.mln:5:\d+: expected"),
]


@pytest.mark.parametrize(("case", "mln", "message"), MLN_CASES, ids=[c[0] for c in MLN_CASES])
def test_a_bad_mln_file_is_named(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], case: str, mln: bytes, message: str
) -> None:
    (tmp_path / "in.mln").write_bytes(mln)
    (tmp_path / "in.db").write_text(DB_TEXT)
    out = tmp_path / "out.mln"
    args = ["learn", "--mln", str(tmp_path / "in.mln"), "--db", str(tmp_path / "in.db")]
    assert main([*args, "-o", str(out)]) == 2, case
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("\n") == 1
    assert err.startswith("graspaff-mln: error: ")
    assert re.search(message, err), err
    assert not out.exists()


DB_CASES: list[tuple[str, str, bytes, str]] = [
    ("learn", "empty", b"", r"in.db: no true or false atom in any world"),
    ("learn", "separators only", b"---\n---\n---\n", r"in.db: no true or false atom"),
    ("learn", "comments only", b"// nothing\n/* at all */\n", r"no true or false atom"),
    ("learn", "binary", bytes(range(256)), r"in.db: byte 128 \(0x80\) is not UTF-8"),
    ("learn", "utf-16", DB_TEXT.encode("utf-16"), r"in.db: byte 0 \(0xff\) is not UTF-8"),
    ("learn", "unknown predicate", b"hasColour(x, red)\n", r"in.db:1: unknown predicate"),
    ("learn", "wrong arity", b"hasShape(x)\n", r"in.db:1: hasShape takes 2 arguments, got 1"),
    ("learn", "not an atom", b"hasShape(x, cube\n", r"in.db:1:\d+: expected"),
    ("learn", "soft truth above 1", b"1.5 hasShape(x, cube)\n", r"in.db:1:1: expected a soft"),
    ("learn", "conflict", b"hasShape(x, cube)\n!hasShape(x, cube)\n", r"in.db:2: conflicting"),
    ("query", "misspelt constant", b"hasShape(x, cylindr)\n", r"constant 'cylindr' is not in"),
    ("query", "unknown predicate", b"hasColour(x, red)\n", r"in.db:1: unknown predicate"),
    ("query", "two worlds", DB_TEXT.encode(), r"query needs exactly one evidence world, got 2"),
    ("query", "binary", b"\xff\xfe\x00\x01", r"in.db: byte 0 \(0xff\) is not UTF-8"),
]


@pytest.mark.parametrize(
    ("command", "case", "db", "message"), DB_CASES, ids=[f"{c[0]}-{c[1]}" for c in DB_CASES]
)
def test_a_bad_database_is_named(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    command: str,
    case: str,
    db: bytes,
    message: str,
) -> None:
    (tmp_path / "in.mln").write_text(MLN_TEXT)
    (tmp_path / "in.db").write_bytes(db)
    args = [command, "--mln", str(tmp_path / "in.mln"), "--db", str(tmp_path / "in.db")]
    args += ["-o", str(tmp_path / "out.mln")] if command == "learn" else ["--queries", "hasAff"]
    assert main(args) == 2, case
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.startswith("graspaff-mln: error: ")
    assert re.search(message, err), err


QUERY_CASES = [
    ("", r"--queries '' names no predicate or formula"),
    (",,", r"names no predicate or formula"),
    ("nothere", r"--queries: 'nothere' is not a declared predicate \(hasShape, hasAff\)"),
    ("hasAff(x", r"<query>:1:9: expected ',' or '\)'"),
    ("hasAff(x,cut,y)", r"hasAff takes 2 arguments, got 3"),
    ("hasAff(x,zzz)", r"unknown constant 'zzz' of domain 'aff'"),
    ("hasAff(x,cut) v hasAff(x,pour)", r"queries must be predicate names or conjunctions"),
]


@pytest.mark.parametrize(
    ("queries", "message"), QUERY_CASES, ids=[q or "empty" for q, _ in QUERY_CASES]
)
def test_a_bad_query_is_named(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], queries: str, message: str
) -> None:
    (tmp_path / "in.mln").write_text(MLN_TEXT)
    (tmp_path / "q.db").write_text("hasShape(x, sphere)\n")
    args = ["query", "--mln", str(tmp_path / "in.mln"), "--db", str(tmp_path / "q.db")]
    assert main([*args, "--queries", queries]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and re.search(message, err), err


def test_a_grounding_too_large_is_refused_with_its_size(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    values = ", ".join(f"c{i}" for i in range(1000))
    text = f"thing = {{{values}}}\nrel(thing, thing)\n0 rel(?a,?b) ^ rel(?b,?c) => rel(?a,?c)\n"
    (tmp_path / "big.mln").write_text(text)
    (tmp_path / "big.db").write_text("rel(c1, c2)\n")
    args = ["learn", "--mln", str(tmp_path / "big.mln"), "--db", str(tmp_path / "big.db")]
    assert main([*args, "-o", str(tmp_path / "o.mln")]) == 2
    err = capsys.readouterr().err
    assert "grounding would make 1,000,000,000 ground formulas, over the limit of 20,000,000" in err
    assert "--max-groundings" in err
    small = ["learn", "--mln", str(tmp_path / "in.mln"), "--db", str(tmp_path / "in.db")]
    (tmp_path / "in.mln").write_text(MLN_TEXT)
    (tmp_path / "in.db").write_text(DB_TEXT)
    assert main([*small, "-o", str(tmp_path / "o.mln"), "--max-groundings", "3"]) == 2
    assert "makes 4" in capsys.readouterr().err
    assert main([*small, "-o", str(tmp_path / "o.mln"), "--max-groundings", "4"]) == 0


def test_a_hard_formula_the_training_worlds_break_is_an_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "in.mln").write_text(HEAD + "hasShape(?o, cube) => hasAff(?o, cut).\n")
    (tmp_path / "in.db").write_text(DB_TEXT + "---\nhasShape(x, cube)\nhasAff(x, pour)\n")
    args = ["learn", "--mln", str(tmp_path / "in.mln"), "--db", str(tmp_path / "in.db")]
    assert main([*args, "-o", str(tmp_path / "o.mln")]) == 2
    err = capsys.readouterr().err
    assert "in.db, world 3: hard formula 'hasShape(?o,cube) => hasAff(?o,cut)' is false" in err


ARG_CASES = [
    (["learn", "--maxiter", "0"], "argument --maxiter: expected a whole number of at least 1"),
    (["learn", "--maxiter", "-5"], "argument --maxiter: expected a whole number of at least 1"),
    (["learn", "--maxiter", "many"], "argument --maxiter: invalid at_least_1 value"),
    (["learn", "--method", "magic"], "argument --method: invalid choice"),
    (["query", "--queries", "hasAff", "--samples", "0"], "argument --samples: expected"),
    (["query", "--queries", "hasAff", "--chains", "0"], "argument --chains: expected"),
    (["query", "--queries", "hasAff", "--burn-in", "-1"], "argument --burn-in: expected"),
    (["query", "--queries", "hasAff", "--method", "bp"], "argument --method: invalid choice"),
    (["learn", "--grammar", "lisp"], "argument --grammar: invalid choice"),
]


@pytest.mark.parametrize(("args", "message"), ARG_CASES, ids=[" ".join(a) for a, _ in ARG_CASES])
def test_a_bad_argument_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    (tmp_path / "in.mln").write_text(MLN_TEXT)
    (tmp_path / "in.db").write_text("hasShape(x, cube)\n")
    files = ["--mln", str(tmp_path / "in.mln"), "--db", str(tmp_path / "in.db")]
    extra = ["-o", str(tmp_path / "out.mln")] if args[0] == "learn" else []
    with pytest.raises(SystemExit) as stop:
        main([args[0], *files, *extra, *args[1:]])
    assert stop.value.code == 2
    assert message in capsys.readouterr().err


def test_missing_files_are_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "in.mln").write_text(MLN_TEXT)
    args = ["learn", "--mln", str(tmp_path / "nowhere.mln"), "--db", "x.db", "-o", "o.mln"]
    assert main(args) == 2
    assert "cannot read" in capsys.readouterr().err
    args = ["learn", "--mln", str(tmp_path / "in.mln"), "--db", str(tmp_path), "-o", "o.mln"]
    assert main(args) == 2
    assert "cannot read" in capsys.readouterr().err


def test_good_inputs_still_learn_and_answer(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "in.mln").write_text(
        MLN_TEXT.replace("0 hasShape", "-inf hasShape(?o,cube) ^ hasAff(?o,pour)\n0 hasShape")
    )
    (tmp_path / "in.db").write_text(DB_TEXT)
    (tmp_path / "q.db").write_text("hasShape(x, sphere)\n")
    files = ["--mln", str(tmp_path / "in.mln"), "--db", str(tmp_path / "in.db")]
    assert main(["learn", *files, "-o", str(tmp_path / "out.mln")]) == 0
    query = ["query", "--mln", str(tmp_path / "out.mln"), "--db", str(tmp_path / "q.db")]
    assert main([*query, "--queries", "hasAff"]) == 0
    assert "hasAff(x,pour)" in capsys.readouterr().out
