"""Gibbs and MC-SAT at their default settings against exact inference (seeded statistical tests).

Tolerance 0.01: with the defaults (128 chains x 1,000 samples, Rao-Blackwellised single-atom
marginals) the Monte-Carlo standard error of these marginals is at most about 0.0035 (smokers'
slowly mixing Smokes atoms, measured over seeds), so 0.01 is a 3-sigma bound.  Warnings are
errors in this suite, so a test also fails when the chains report poor mixing (split R-hat).
"""

from __future__ import annotations

import json
from itertools import pairwise
from pathlib import Path

import numpy as np
import pytest

from graspaff.mln import MLN, Database, compile_mln, infer, read_databases
from graspaff.mln.cli import main
from graspaff.mln.infer.driver import MLNMixingWarning, split_rhat
from graspaff.mln.infer.kernels import GibbsKernel, MCSATKernel, _slice_codes

from .test_inference import QUERIES, evidence, random_mln

EXAMPLES = Path(__file__).resolve().parents[2] / ".." / "shared" / "datasets" / "pracmln-examples"
REFERENCES = EXAMPLES / "reference_marginals.json"
# pracmln's exact answers in reference_marginals.json hold in the open world (its query.conf's
# "cw": 0), except where they were computed with closed-world predicates (hmm's "cw_preds": "seq")
# or all of them (smokers).
CLOSED_WORLD = {"hmm", "smokers"}
TOLERANCE = 0.01


def _reference_cases() -> list[object]:
    if not REFERENCES.is_file():
        reason = f"shared pracmln examples not available at {EXAMPLES}"
        return [pytest.param(None, marks=pytest.mark.skip(reason=reason))]
    cases = json.loads(REFERENCES.read_text())
    return [
        pytest.param(i, id=f"{Path(c['mln']).stem}-{Path(c['dbs'][0]).stem}")
        for i, c in enumerate(cases)
    ]


def _example(index: int) -> tuple[MLN, Database, list[str], bool, dict[str, float]]:
    case = json.loads(REFERENCES.read_text())[index]
    mln = MLN.from_file(EXAMPLES / case["mln"], grammar=case["grammar"].lower())
    db = read_databases(EXAMPLES / case["dbs"][0], mln)[0]
    closed = case["mln"].split("/")[0] in CLOSED_WORLD
    return mln, db, case["queries"].split(","), closed, case["results"]


@pytest.mark.parametrize("index", _reference_cases())
def test_exact_equals_pracmln_reference(index: int) -> None:
    mln, db, queries, closed, reference = _example(index)
    exact = infer(mln, db, queries, closed_world=closed)
    shared = [k for k in reference if k in exact]
    assert shared
    # the atoms we leave out are hard evidence, which pracmln reports as 0 or 1
    assert all(reference[k] in (0.0, 1.0) for k in reference if k not in exact)
    np.testing.assert_allclose(
        [exact[k] for k in shared], [reference[k] for k in shared], atol=1e-9
    )


@pytest.mark.slow
@pytest.mark.parametrize("method", ["gibbs", "mcsat"])
@pytest.mark.parametrize("index", _reference_cases())
def test_samplers_match_exact_on_pracmln_examples(index: int, method: str) -> None:
    mln, db, queries, closed, _ = _example(index)
    model = compile_mln(mln, databases=[db])
    exact = model.query(db, queries, closed_world=closed)
    approx = model.query(db, queries, method=method, seed=index, closed_world=closed)
    assert approx.keys() == exact.keys()
    assert max(abs(approx[k] - exact[k]) for k in exact) < TOLERANCE


@pytest.mark.slow
@pytest.mark.parametrize("method", ["gibbs", "mcsat"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_samplers_match_exact_on_random_networks(seed: int, method: str) -> None:
    mln = random_mln(np.random.default_rng(seed))
    exact = infer(mln, evidence(), QUERIES, closed_world=False)
    approx = infer(
        mln, evidence(), QUERIES, method=method, rng=np.random.default_rng(seed), closed_world=False
    )
    assert max(abs(approx[k] - exact[k]) for k in exact) < TOLERANCE


def _functional_mln(rng: np.random.Generator, values: int) -> MLN:
    """Two people choosing one of ``values`` items (a functional block each), with item weights,
    an agreement term, a hard rule and a near-deterministic one."""
    items = [f"I{k}" for k in range(values)]
    lines = [
        "person = {A, B}",
        f"item = {{{', '.join(items)}}}",
        "pick(person, item!)",
        "likes(person, item)",
        "smokes(person)",
        "cancer(person)",
    ]
    lines += [
        f"{w:.3f} pick(?x, {i})" for w, i in zip(rng.normal(0, 1, values), items, strict=True)
    ]
    lines += [
        "1.5 pick(?x, ?i) ^ pick(?y, ?i) ^ ?x =/= ?y",
        "2 pick(?x, ?i) ^ likes(?x, ?i)",
        "-1 smokes(?x) ^ pick(?x, I3)",
        "smokes(?x) => cancer(?x).",
        "-6 cancer(?x) ^ pick(?x, I1)",
        "0.7 smokes(?x)",
    ]
    return MLN.from_text("\n".join(lines) + "\n")


@pytest.mark.slow
@pytest.mark.parametrize("method", ["gibbs", "mcsat"])
def test_samplers_on_21_valued_functional_blocks_closed_world(method: str) -> None:
    mln = _functional_mln(np.random.default_rng(11), 21)
    db = Database.from_atoms(["likes(A,I2)", "likes(B,I5)"])
    queries = ["pick", "smokes", "cancer"]
    exact = infer(mln, db, queries)
    approx = infer(mln, db, queries, method=method, seed=3)
    assert len(exact) == 2 * 21 + 4
    assert max(abs(approx[k] - exact[k]) for k in exact) < TOLERANCE


def _bimodal_mln(atoms: int) -> MLN:
    """``atoms`` atoms pushed to be all equal by a chain of strong equivalences (two modes)."""
    names = [f"C{k}" for k in range(atoms)]
    ring = "\n".join(f"12 p({a}) <=> p({b})" for a, b in pairwise(names))
    return MLN.from_text(f"thing = {{{', '.join(names)}}}\np(thing)\n{ring}\n")


def test_gibbs_warns_when_chains_disagree() -> None:
    model = compile_mln(_bimodal_mln(14))
    with pytest.warns(MLNMixingWarning, match="R-hat"):
        results, diagnostics = model.sample_query(
            Database(), ["p"], "gibbs", seed=0, samples=200, burn_in=20, chains=16
        )
    assert diagnostics["mixed"] is False
    top = diagnostics["max_rhat"]
    assert top == "inf" or (isinstance(top, float) and top > 1.05)
    assert set(results) == set(diagnostics["rhat"])  # type: ignore[call-overload]
    json.dumps(diagnostics, allow_nan=False)


def test_split_rhat() -> None:
    same = np.full((4, 1), 0.3)
    assert split_rhat(same, same, 100)[0] == pytest.approx(1.0, abs=0.01)
    stuck = np.array([[0.0], [1.0]])
    assert split_rhat(stuck, stuck, 100)[0] == np.inf
    assert split_rhat(np.zeros((2, 1)), np.zeros((2, 1)), 100)[0] == 1.0
    assert np.isnan(split_rhat(same, same, 1)[0])
    apart = np.array([[0.2], [0.8]])
    assert split_rhat(apart, apart, 100)[0] == pytest.approx(1.316, abs=1e-3)


def test_samplers_reject_bad_settings() -> None:
    model = compile_mln(_bimodal_mln(3))
    with pytest.raises(Exception, match="samples and chains must be positive"):
        model.query(Database(), ["p"], method="mcsat", seed=0, chains=0)
    with pytest.raises(Exception, match="unknown sampling method"):
        model.sample(Database(), ["p"], "walksat", seed=0)


def test_cli_json_carries_diagnostics(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "m.mln").write_text(
        "person = {A, B}\nsmokes(person)\ncancer(person)\n1 smokes(?x) => cancer(?x)\n"
    )
    (tmp_path / "e.db").write_text("smokes(A)\n")
    args = ["query", "--mln", str(tmp_path / "m.mln"), "--db", str(tmp_path / "e.db")]
    args += ["--queries", "cancer", "--method", "mcsat", "--samples", "200", "--json"]
    assert main(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["results"]) == {"cancer(A)", "cancer(B)"}
    diag = out["diagnostics"]
    assert diag["method"] == "mcsat" and diag["samples"] == 200 and diag["mixed"] is True
    assert set(diag["rhat"]) == set(out["results"])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_slice_tables_draw_as_the_direct_slice_sweep(seed: int) -> None:
    model = compile_mln(random_mln(np.random.default_rng(seed)), databases=[evidence()])
    qs = model.queries(QUERIES)
    _, groups = model._groups(model._check(evidence())[:1], qs, False)
    kernel = MCSATKernel(groups[0][1])
    assert kernel.slice_tables is not None
    assert any(t is not None for t in kernel.slice_tables)
    rng = np.random.default_rng(seed)
    world = kernel.init(rng, 64)
    for _ in range(5):
        world, _ = kernel.step(world, rng)
        truth = kernel.pattern_truth(world)
        coin = rng.random(truth.shape) < kernel.keep_prob[None]
        need_true = kernel.hard[None] | (coin & truth & kernel.positive[None])
        need_false = coin & ~truth & kernel.negative[None]
        sweeper = kernel.sweeper
        direct = sweeper.slice_sweep(world.copy(), np.random.default_rng(7), need_true, need_false)
        looked_up = sweeper.slice_sweep(
            world.copy(), np.random.default_rng(7), need_true, need_false, kernel.slice_tables
        )
        np.testing.assert_array_equal(looked_up, direct)
        after = kernel.pattern_truth(looked_up)
        assert not ((need_true & ~after) | (need_false & after)).any()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_gibbs_state_tables_equal_the_direct_conditionals(seed: int) -> None:
    """On a small network Gibbs looks each colour's conditionals up by the whole local world; the
    tables read from the blanket tables equal those computed from the formulas directly, and a
    step by them keeps the hard formulas."""
    model = compile_mln(random_mln(np.random.default_rng(seed)), databases=[evidence()])
    qs = model.queries(QUERIES)
    _, groups = model._groups(model._check(evidence())[:1], qs, False)
    kernel = GibbsKernel(groups[0][1])
    assert kernel.state_tables is not None and kernel.tables is not None
    assert any(t is not None for t in kernel.tables)
    sweeper = kernel.sweeper
    direct = sweeper.state_tables(kernel.soft, kernel.hard, [None] * len(sweeper.colours))
    assert direct is not None
    for looked_up, computed in zip(kernel.state_tables, direct, strict=True):
        np.testing.assert_allclose(looked_up.cdf, computed.cdf, atol=1e-12)
        np.testing.assert_allclose(looked_up.cond, computed.cond, atol=1e-12)
    rng = np.random.default_rng(seed)
    world, values, probs = kernel.steps(kernel.init(rng, 64), rng, 5, np.arange(kernel.h))
    assert kernel.pattern_truth(world)[:, kernel.hard].all()
    assert values.shape == probs.shape == (5, 64, kernel.h)
    assert ((probs >= 0) & (probs <= 1)).all()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_mcsat_slice_moves_on_codes_draw_as_the_direct_slice_sweep(seed: int) -> None:
    model = compile_mln(random_mln(np.random.default_rng(seed)), databases=[evidence()])
    qs = model.queries(QUERIES)
    _, groups = model._groups(model._check(evidence())[:1], qs, False)
    kernel = MCSATKernel(groups[0][1])
    assert kernel.state_tables is not None and kernel.pair_tables is not None
    assert kernel.formula_truth is not None
    rng = np.random.default_rng(seed)
    world = kernel.init(rng, 64)
    for _ in range(5):
        world, _, _ = kernel.steps(world, rng, 1, np.zeros(0, dtype=np.int64))
        truth = kernel.pattern_truth(world)
        code = kernel.encode(world)
        np.testing.assert_array_equal(kernel.formula_truth[code], truth)
        coin = rng.random(truth.shape) < kernel.keep_prob[None]
        need_true = kernel.hard[None] | (coin & truth & kernel.positive[None])
        need_false = coin & ~truth & kernel.negative[None]
        direct = kernel.sweeper.slice_sweep(
            world.copy(), np.random.default_rng(7), need_true, need_false
        )
        draws = np.random.default_rng(7)
        for c, col in enumerate(kernel.sweeper.colours):
            u = draws.random((len(code), len(col.atoms), 1))
            code = _slice_codes(
                col,
                kernel.state_tables[c],
                kernel.pair_tables[c],
                code,
                need_true,
                need_true | need_false,
                u,
            )
        np.testing.assert_array_equal(code, kernel.encode(direct))
