"""What a pracmln 1.2.4 user's files rely on: PRACGrammar constants, ``#unique``, ``#fuzzy``,
probability constraints, Python-literal weights, per-world learning and pracmln's config files."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from graspaff.mln import (
    MLN,
    MLNError,
    MLNEvidenceError,
    MLNSyntaxError,
    MLNWarning,
    learn,
    read_databases,
)
from graspaff.mln.cli import main
from graspaff.mln.conf import read_conf
from graspaff.mln.ground import ground_mln
from graspaff.mln.learn import _present_atoms, _present_constants, _worlds, pll_problem
from graspaff.mln.logic import Atom, Const, Not
from graspaff.mln.syntax import parse_formula, parse_weight


@pytest.mark.parametrize(
    "name", ["ja!_", "Grüne", "a.b", "x:y", "s;t", "$5", "~n", "a\\b", "in/out"]
)
def test_prac_constants_take_pracmlns_characters(name: str) -> None:
    assert parse_formula(f"p({name}) ^ !p(?x)") is not None
    mln = MLN.from_text(f"dom = {{{name}, B}}\np(dom)\n1 p({name})\n")
    assert mln.domains["dom"] == (name, "B")
    assert mln.formulas[0].body == Atom("p", (Const(name),))
    assert read_databases(f"p({name})\n!p(B)\n", mln)[0].evidence[("p", (name,))] == 1.0
    again = MLN.from_text(mln.to_text())
    assert again.formulas == mln.formulas


def test_a_trailing_dot_marks_a_hard_formula_before_constants_are_read() -> None:
    mln = MLN.from_text("p(dom)\nq(dom)\np(?x) ^ ?x = A.b.\n")
    assert mln.formulas[0].hard
    assert "A.b" in mln.format(mln.formulas[0])


def test_standard_grammar_keeps_its_own_constants() -> None:
    with pytest.raises(MLNSyntaxError):
        MLN.from_text("p(dom)\n1 p(Ja!_)\n", grammar="Standard")


def test_unique_expands_to_pracmlns_combinations() -> None:
    text = "val = {1, 2}\nt(val, val)\n#unique{+?a,+?b}\n0 t(+?a, +?b)\n"
    mln = MLN.from_text(text)
    assert [mln.format(f) for f in mln.expand(mln.collect_domains())] == ["t(1,2)"]
    three = MLN.from_text(text.replace("{1, 2}", "{1, 2, 3}"))
    formulas = [three.format(f) for f in three.expand(three.collect_domains())]
    assert formulas == ["t(1,2)", "t(1,3)", "t(2,3)"]


def test_unique_over_different_domains_changes_nothing() -> None:
    mln = MLN.from_text(
        "a = {1, 2}\nb = {X, Y}\nt(a, b)\n#unique{+?u,+?v}\n0 t(+?u, +?v)\n0 t(+?u, +?v)\n"
    )
    expanded = [mln.format(f) for f in mln.expand(mln.collect_domains())]
    assert expanded[:4] == expanded[4:] and len(expanded) == 8


def test_fuzzy_predicates_are_binary_with_a_warning() -> None:
    with pytest.warns(MLNWarning, match=r"m.mln:2: #fuzzy.*treated as binary"):
        mln = MLN.from_text("p(dom)\n#fuzzy\nwarm(dom)\n1 warm(?x) => p(?x)\n", source="m.mln")
    assert mln.predicates["warm"].functional is None
    expected = r"m.mln:3:1: expected a predicate declaration"
    with pytest.raises(MLNSyntaxError, match=expected), pytest.warns(MLNWarning):
        MLN.from_text("p(dom)\n#fuzzy\n1 p(?x)\n", source="m.mln")


@pytest.mark.parametrize("line", ["P(p(A)) = 0.1", "P(p(?x))=0.10", "R(p(A)) = .5", "SE(p(B))=1"])
def test_probability_constraints_are_refused_by_name(line: str) -> None:
    with pytest.raises(
        MLNSyntaxError, match=r"m.mln:2:1: .*probability constraints.*not supported"
    ):
        MLN.from_text(f"p(dom)\n{line}\n", source="m.mln")


def test_variable_definitions_are_refused_by_name() -> None:
    with pytest.raises(MLNSyntaxError, match=r"m.mln:1:1: .*variable definitions.*not supported"):
        MLN.from_text("$w = 1\np(dom)\n", source="m.mln")
    assert MLN.from_text("p(dom)\n1 p($w) ^ $w = ?x\n").formulas[0].weight == 1


def test_python_literal_weights() -> None:
    assert parse_weight("float('inf')") == math.inf
    assert parse_weight("-float('inf')") == -math.inf
    assert parse_weight('float("2.5")*2') == 5.0
    mln = MLN.from_text("p(dom)\n-float('inf') p(A)\nfloat('0.5') p(B)\n")
    assert mln.formulas[0].hard and mln.formulas[0].body == Not(Atom("p", (Const("A"),)))
    assert mln.formulas[1].weight == 0.5


@pytest.mark.parametrize(
    "weight", ["float('x')", "float('nan')", "float(__import__)", "float('1')x"]
)
def test_a_bad_python_literal_weight_is_named(weight: str) -> None:
    with pytest.raises(MLNSyntaxError, match=r"m.mln:2:1: expected a finite weight"):
        MLN.from_text(f"p(dom)\n{weight} p(A)\n", source="m.mln")


ENTITY_MLN = "has(ent, col!)\nbig(ent)\n0.5 big(?e) => has(?e, Red)\n-0.3 has(?e, Blue)\n"
#: B exists in world 1 only, C in world 3 only.
ENTITY_DB = "has(A,Red)\nbig(A)\nhas(B,Blue)\n---\nhas(A,Blue)\n---\nhas(C,Red)\nbig(C)\n"


def test_each_world_is_scored_over_its_own_constants_as_pracmln_grounds_it() -> None:
    mln = MLN.from_text(ENTITY_MLN)
    dbs = read_databases(ENTITY_DB, mln)
    model = ground_mln(mln, mln.collect_domains(dbs))
    together = pll_problem(
        model, _worlds(model, dbs), model.space.blocks, _present_atoms(mln, model, dbs)
    )
    alone = []
    for db in dbs:  # pracmln: one MRF per database, over the database's own domains
        own = ground_mln(mln, mln.collect_domains([db]))
        alone.append(pll_problem(own, _worlds(own, [db]), own.space.blocks))
    rng = np.random.default_rng(0)
    for theta in rng.normal(size=(5, 2)):
        value, grad = together.objective(theta)
        parts = [p.objective(theta) for p in alone]
        assert value == pytest.approx(sum(v for v, _ in parts), rel=1e-12)
        np.testing.assert_allclose(grad, sum(g for _, g in parts), rtol=1e-12)
    assert learn(mln, dbs).weights.shape == (2,)


EXIST_MLN = (
    "has(ent, col!)\nbig(ent)\nfriends(ent, ent)\n"
    "0.5 big(?e) => has(?e, Red)\n"
    "0.7 EXIST ?y (friends(?x,?y) ^ big(?y))\n"
    "-0.4 !(EXIST ?y (friends(?x,?y) ^ has(?y,Blue)))\n"
    "0.3 big(?x) <=> EXIST ?y,?c (friends(?y,?x) ^ has(?y,?c))\n"
    "0.2 EXIST ?y (friends(?x,?y) ^ !(EXIST ?z (friends(?y,?z) ^ big(?z))))\n"
)
#: Each world has its own entities (A in every one; B, C, D in some), and friends across them.
EXIST_DB = (
    "has(A,Red)\nbig(A)\nhas(B,Blue)\nfriends(A,B)\nfriends(B,A)\n---\n"
    "has(A,Blue)\nhas(C,Red)\nbig(C)\nfriends(C,A)\n---\n"
    "has(A,Red)\nhas(D,Red)\nhas(C,Blue)\nfriends(A,D)\nfriends(D,C)\nbig(D)\n"
)
#: pracmln 1.2.4's BPLL objective on EXIST_MLN and EXIST_DB (written to files) at the weights
#: ``default_rng(1).normal(size=5)``: ``tests/mln/pracmln_objectives.py --at e.mln e.db 1``.
PRACMLN_EXIST_OBJECTIVE = 22.991581132483475


def test_an_existential_is_taken_over_the_constants_each_world_has() -> None:
    """pracmln grounds each database over its own constants, so ``EXIST ?y`` ranges over the
    entities of that world (at any depth and sign); the ground formulas stay, where their free
    variables' entities exist."""
    mln = MLN.from_text(EXIST_MLN)
    dbs = read_databases(EXIST_DB, mln)
    model = ground_mln(mln, mln.collect_domains(dbs))
    present = _present_atoms(mln, model, dbs)
    constants = _present_constants(mln, model, dbs)
    assert present is not None and constants is not None
    together = pll_problem(
        model, _worlds(model, dbs), model.space.blocks, present, constants=constants
    )
    alone = []
    for db in dbs:
        own = ground_mln(mln, mln.collect_domains([db]))
        alone.append(pll_problem(own, _worlds(own, [db]), own.space.blocks))
    rng = np.random.default_rng(1)
    thetas = rng.normal(size=(5, len(model.formulas)))
    assert together.objective(thetas[0])[0] == pytest.approx(PRACMLN_EXIST_OBJECTIVE, rel=1e-12)
    for theta in thetas:
        value, grad = together.objective(theta)
        parts = [p.objective(theta) for p in alone]
        assert value == pytest.approx(sum(v for v, _ in parts), rel=1e-12)
        np.testing.assert_allclose(grad, sum(g for _, g in parts), rtol=1e-12, atol=1e-12)
    learnt = learn(mln, dbs)
    assert np.isfinite(learnt.weights).all()


def test_a_hard_existential_is_checked_over_each_worlds_own_constants() -> None:
    mln = MLN.from_text("q(ent)\np(ent)\nEXIST ?y (q(?y)).\n0.5 p(?x)\n")
    assert learn(mln, read_databases("q(A)\np(A)\n---\np(B)\nq(B)\n", mln)).weights[1] > 0
    dbs = read_databases("q(A)\np(A)\n---\np(B)\nq(B)\n---\np(C)\n", mln)
    with pytest.raises(MLNError, match=r"world 3: hard formula 'EXIST \?y \(q\(\?y\)\)'"):
        learn(mln, dbs)


def test_a_world_with_an_empty_functional_block_is_named(tmp_path: Path) -> None:
    mln = MLN.from_text(ENTITY_MLN)
    path = tmp_path / "train.db"
    path.write_text(ENTITY_DB + "---\n\n---\nbig(D)\n")
    dbs = read_databases(path, mln)
    assert [db.world for db in dbs] == [1, 2, 3, 5]  # world 4 is empty and dropped
    with pytest.raises(MLNEvidenceError) as err:
        learn(mln, dbs)
    assert str(err.value).startswith(
        f"{path}, world 5: the functional block {{has(D,Red), has(D,Blue)}} needs exactly one "
        "true atom, this training world has 0"
    )


def test_learning_starts_at_zero_unless_initial_weights_are_given(tmp_path: Path) -> None:
    mln = MLN.from_text("p(dom)\nq(dom)\n3 p(?x) => q(?x)\n-2 q(?x)\n")
    dbs = read_databases("p(A)\nq(A)\n---\np(B)\n!q(B)\n", mln)
    zero = MLN.from_text("p(dom)\nq(dom)\n0 p(?x) => q(?x)\n0 q(?x)\n")
    np.testing.assert_allclose(
        learn(mln, dbs, maxiter=1).weights, learn(zero, dbs, maxiter=1).weights
    )
    np.testing.assert_allclose(
        learn(mln, dbs, maxiter=1, initial=mln).weights,
        learn(zero, dbs, maxiter=1, initial=mln).weights,
    )
    assert not np.allclose(
        learn(mln, dbs, maxiter=1).weights, learn(mln, dbs, maxiter=1, initial=mln).weights
    )
    other = MLN.from_text("p(dom)\nq(dom)\n1 q(?x)\n")
    with pytest.raises(MLNError, match="initial weights' MLN expands to 1 formulas"):
        learn(mln, dbs, initial=other)
    (tmp_path / "m.mln").write_text(mln.to_text())
    (tmp_path / "t.db").write_text("p(A)\nq(A)\n---\np(B)\n!q(B)\n")
    base = [
        "learn",
        "--mln",
        str(tmp_path / "m.mln"),
        "--db",
        str(tmp_path / "t.db"),
        "--maxiter",
        "1",
    ]
    assert main([*base, "-o", str(tmp_path / "a.mln")]) == 0
    assert main([*base, "--init", str(tmp_path / "m.mln"), "-o", str(tmp_path / "b.mln")]) == 0
    assert (tmp_path / "a.mln").read_text() != (tmp_path / "b.mln").read_text()


def _conf(tmp_path: Path, text: str) -> Path:
    (tmp_path / "mlns").mkdir(exist_ok=True)
    (tmp_path / "dbs").mkdir(exist_ok=True)
    (tmp_path / "mlns" / "m.mln").write_text(
        "person = {A, B}\nsmokes(person)\ncancer(person)\n1 smokes(?x) => cancer(?x)\n"
    )
    (tmp_path / "dbs" / "e.db").write_text("smokes(A)\n")
    path = tmp_path / "x.conf"
    path.write_text(text)
    return path


def test_conf_files_json_and_python_literal(tmp_path: Path) -> None:
    path = _conf(
        tmp_path,
        '{"mln": "m.mln", "db": "e.db", "grammar": "PRACGrammar", "method": "BPLL", '
        '"use_prior": 1, "prior_mean": "0", "prior_stdev": "5", "window_loc": "1x1"}',
    )
    conf = read_conf(path, "learn")
    assert conf.mln == [tmp_path / "mlns" / "m.mln"] and conf.db == [tmp_path / "dbs" / "e.db"]
    assert (conf.method, conf.prior_sigma, conf.grammar) == ("bpll", 5.0, "PRACGrammar")
    path.write_text("{'mln': 'm.mln', 'queries': 'cancer', 'cw': 1, 'params': 'maxsteps=50,p=0.6'}")
    conf = read_conf(path, "query")
    assert (conf.queries, conf.closed_world, conf.samples) == ("cancer", True, 50)
    assert conf.ignored == ["params p"]


@pytest.mark.parametrize(
    ("text", "command", "message"),
    [
        ('{"mln": "m.mln",\n "db": }', "learn", r"x.conf:2:8: expected a pracmln config"),
        ("[1, 2]", "learn", r"x.conf: expected a pracmln config"),
        ('{"logic": "FuzzyLogic"}', "learn", r"'logic': 'FuzzyLogic' is not supported"),
        ('{"mln": "none.mln"}', "learn", r"no file 'none.mln'"),
        ('{"use_prior": 1, "prior_mean": "1"}', "learn", r"only a zero-mean Gaussian prior"),
        ('{"discr_preds": 1}', "learn", r"discriminative learning is not supported"),
        ('{"cw": "maybe"}', "query", r"'cw': expected 0 or 1"),
        ('{"params": "p"}', "query", r"'params': expected name=value"),
    ],
)
def test_a_bad_conf_is_named(tmp_path: Path, text: str, command: str, message: str) -> None:
    with pytest.raises(MLNError, match=message):
        read_conf(_conf(tmp_path, text), command)


def test_query_conf_method_we_lack_is_named_unless_overridden(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _conf(
        tmp_path,
        '{"mln": "m.mln", "db": "e.db", "method": "WCSPInference", '
        '"queries": "cancer", "cw_preds": "smokes"}',
    )
    assert main(["query", "--conf", str(path)]) == 2
    assert "'WCSPInference' is not supported" in capsys.readouterr().err
    assert main(["query", "--conf", str(path), "--method", "exact", "--json"]) == 0
    out = capsys.readouterr().out
    assert '"cancer(A)"' in out and '"cancer(B)"' in out


def test_cw_preds_cannot_close_a_functional_predicate(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _conf(tmp_path, '{"mln": "m.mln", "db": "e.db", "queries": "cancer"}')
    (tmp_path / "mlns" / "m.mln").write_text(
        "c = {R, G}\ncol(person, c!)\ncancer(person)\n1 col(?x, R) => cancer(?x)\n"
    )
    (tmp_path / "dbs" / "e.db").write_text("cancer(A)\n")
    path.write_text('{"mln": "m.mln", "db": "e.db", "queries": "cancer", "cw_preds": "col"}')
    assert main(["query", "--conf", str(path)]) == 2
    assert "cannot apply to the functional predicate 'col'" in capsys.readouterr().err
