"""pracmln 1.2.4's own example folders, read from ``../shared/datasets/pracmln-examples``: each
parses with its grammar, exact answers equal pracmln's EnumerationAsk, and learning with the
example's ``learn.conf`` runs (or is refused naming what pracmln's settings ask for)."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import ArrayLike

from graspaff.mln import MLN, Database, MLNSyntaxError, compile_mln, learn, read_databases
from graspaff.mln.cli import _close, main
from graspaff.mln.conf import read_conf
from graspaff.mln.learn import pll_problem

EXAMPLES = Path(__file__).resolve().parents[2] / ".." / "shared" / "datasets" / "pracmln-examples"
NAMES = ["alarm", "hmm", "smokers", "tweety", "vegetarians", "meals"]
#: Files pracmln 1.2.4 cannot load either, and what our error names.
UNLOADABLE = {
    "hmm.mln": "a declared predicate, found 'Seq'",
    "vegetarian-motivation-probconstraints2.mln": "probability constraints",
}
#: Reference answers computed with the closed-world assumption on, where query.conf has it off
#: (measured: only cw=1 reproduces them).
CLOSED_WORLD_REFERENCE = {("smokers", "smoking-test.db")}


@pytest.fixture
def examples() -> Path:
    if not (EXAMPLES / "reference_marginals.json").is_file():
        pytest.skip("shared pracmln-examples dataset not available")
    return EXAMPLES


def _example(name: str) -> pytest.ParameterSet:
    marks = [pytest.mark.slow] if name == "meals" else []
    return pytest.param(name, marks=marks, id=name)


@pytest.mark.parametrize("name", [_example(n) for n in NAMES])
def test_example_parses_with_its_grammar(examples: Path, name: str) -> None:
    grammar = read_conf(examples / name / "learn.conf", "learn").grammar or "PRAC"
    mlns = sorted((examples / name / "mlns").glob("*.mln"))
    assert mlns
    for path in mlns:
        if path.name in UNLOADABLE:
            with pytest.raises(MLNSyntaxError, match=UNLOADABLE[path.name]):
                MLN.from_file(path, grammar=grammar)
            continue
        mln = MLN.from_file(path, grammar=grammar)
        assert mln.formulas
        for db in sorted((examples / name / "dbs").glob("*.db")):
            assert read_databases(db, mln)


@pytest.mark.parametrize("name", [n for n in NAMES if n != "meals"])
def test_exact_answers_equal_pracmln_enumeration_ask(examples: Path, name: str) -> None:
    entries = [
        e
        for e in json.loads((examples / "reference_marginals.json").read_text())
        if e["mln"].startswith(f"{name}/")
    ]
    assert entries
    conf = read_conf(examples / name / "query.conf", "query")
    for entry in entries:
        mln = MLN.from_file(examples / entry["mln"], grammar=entry["grammar"])
        dbs = [db for p in entry["dbs"] for db in read_databases(examples / p, mln)]
        model = compile_mln(mln, databases=dbs)
        closed = (
            bool(conf.closed_world) or (name, Path(entry["dbs"][0]).name) in CLOSED_WORLD_REFERENCE
        )
        evidence = _close(model, dbs[0], conf.closed_world_preds)
        results = model.query(evidence, entry["queries"], closed_world=closed)
        for atom, p in entry["results"].items():
            if atom in results:
                assert results[atom] == pytest.approx(p, abs=1e-9), (entry["mln"], atom)
            else:  # fixed by the evidence: pracmln reports its truth value
                assert p in (0.0, 1.0), (entry["mln"], atom)


def _objective(mln: MLN, dbs: list[Database], *weights: ArrayLike) -> list[float]:
    """BPLL objective (negative log pseudo-likelihood) at pracmln's start (``#fixweight`` and
    hard formulas at their weights, the others 0), then at each of ``weights``."""
    from graspaff.mln.ground import ground_mln
    from graspaff.mln.learn import _present_atoms, _worlds

    model = ground_mln(mln, mln.collect_domains(dbs))
    worlds = _worlds(model, dbs)
    problem = pll_problem(model, worlds, model.space.blocks, _present_atoms(mln, model, dbs))
    start = np.where(model.fixed, model.weights, 0.0)
    return [problem.objective(np.asarray(w, dtype=float))[0] for w in (start, *weights)]


#: pracmln 1.2.4's own results with each learn.conf (``tests/mln/pracmln_objectives.py``).
PRACMLN = json.loads((Path(__file__).parent / "pracmln_objectives.json").read_text())
#: Where pracmln's objective is not the pseudo-likelihood: pracmln 1.2.4 sums a hard formula's
#: groundings over a block and drops a state only when all of them break it, so on learning.db
#: three states breaking the hard formula keep their mass (3 log 2 more at its start).
OTHER_OBJECTIVE = {"vegetarians"}


@pytest.mark.parametrize("name", list(PRACMLN["examples"]))
def test_learning_with_the_examples_learn_conf(examples: Path, name: str, tmp_path: Path) -> None:
    out = tmp_path / "learnt.mln"
    conf_path = examples / name / "learn.conf"
    assert main(["learn", "--conf", str(conf_path), "-o", str(out)]) == 0
    conf = read_conf(conf_path, "learn")
    mln = MLN.from_file(conf.mln, grammar=conf.grammar or "PRAC")
    learnt = MLN.from_file(out, grammar=conf.grammar or "PRAC")
    dbs = [db for p in conf.db for db in read_databases(p, mln)]
    theirs = PRACMLN["examples"][name]
    at_start, at_ours, at_theirs = _objective(mln, dbs, learnt.weights, theirs["weights"])
    # pracmln's learnt weights, on the same objective: ours are at least as good (L-BFGS tolerance)
    assert at_ours <= at_theirs + 1e-6
    if name not in OTHER_OBJECTIVE:
        # pracmln's own objective is the same function (equal at its start) ...
        assert at_start == pytest.approx(theirs["objective_at_start"], abs=1e-9)
        # ... and ours ends at most at pracmln's
        assert at_ours <= theirs["objective"] + 1e-6


def test_smokers_learning_reaches_pracmlns_own_bpll_result(examples: Path) -> None:
    """``learnt.bpll.smoking-train-smoking.mln`` is pracmln's BPLL result on the training file
    of ``learn.conf`` (weights printed to 6 decimals): the same optimum, objective no worse."""
    conf = read_conf(examples / "smokers" / "learn.conf", "learn")
    mln = MLN.from_file(conf.mln, grammar="Standard")
    dbs = [db for p in conf.db for db in read_databases(p, mln)]
    ours = learn(mln, dbs)
    theirs = MLN.from_file(
        examples / "smokers" / "mlns" / "learnt.bpll.smoking-train-smoking.mln", grammar="Standard"
    )
    np.testing.assert_allclose(ours.weights, theirs.weights, atol=1e-3)
    _, at_ours, at_theirs = _objective(mln, dbs, ours.weights, theirs.weights)
    assert at_ours <= at_theirs + 1e-7  # within L-BFGS tolerance of the 6-decimal optimum


def test_hmm_learn_conf_names_the_missing_learner_and_the_empty_block(
    examples: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    conf = examples / "hmm" / "learn.conf"
    assert main(["learn", "--conf", str(conf), "-o", str(tmp_path / "o.mln")]) == 2
    assert "'CLL' is not supported" in capsys.readouterr().err
    # Its training file is a query world: no state is given, so BPLL has no observed value.
    out = tmp_path / "bpll.mln"
    assert main(["learn", "--conf", str(conf), "--method", "bpll", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "obs_test.db, world 1: the functional block {state(t0,N), state(t0,V)," in err
    assert "needs exactly one true atom, this training world has 0" in err


def test_tweety_query_conf_without_queries_asks_every_predicate(
    examples: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert (
        main(
            [
                "query",
                "--conf",
                str(examples / "tweety" / "query.conf"),
                "--seed",
                "1",
                "--samples",
                "200",
                "--json",
            ]
        )
        == 0
    )
    captured = capsys.readouterr()
    assert "names no queries: all predicates" in captured.err
    results = json.loads(captured.out)["results"]
    assert {"flies(Tweety)", "flies(Opus)", "penguin(Tweety)"} <= set(results)
    assert not any(name.startswith("bird(") for name in results)  # all given as evidence


def test_smokers_query_conf_names_wcsp_inference(
    examples: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["query", "--conf", str(examples / "smokers" / "query.conf")]) == 2
    assert "'WCSPInference' is not supported" in capsys.readouterr().err


def test_query_conf_runs_with_its_settings(
    examples: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    conf = examples / "alarm" / "query.conf"
    assert main(["query", "--conf", str(conf), "--json"]) == 0
    results = json.loads(capsys.readouterr().out)["results"]
    entry = json.loads((examples / "reference_marginals.json").read_text())[0]
    assert entry["mln"] == "alarm/mlns/alarm-kreator.mln"
    for atom, p in results.items():
        assert p == pytest.approx(entry["results"][atom], abs=1e-9)


@pytest.mark.slow
def test_meals_learn_conf_is_refused_naming_file_world_and_formula(
    examples: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    conf = examples / "meals" / "learn.conf"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert main(["learn", "--conf", str(conf), "-o", str(tmp_path / "o.mln")]) == 2
    err = capsys.readouterr().err
    assert "query2.db, world 1: hard formula 'takesPartIn(p,m) =>" in err
