from __future__ import annotations

import numpy as np
import pytest

from graspaff.mln import MLN, MLNError, learn, read_databases
from graspaff.mln.ground import ground_mln
from graspaff.mln.learn import _worlds, pll_problem

TEXT = (
    "person = {A, B}\ncolor = {R, G, Y}\nsmokes(person)\ncancer(person)\n"
    "friends(person, person)\nlikes(person, color!)\n"
    "0 smokes(?x) => cancer(?x)\n0 friends(?x,?y) => (smokes(?x) <=> smokes(?y))\n"
    "0 likes(?x,+?c) ^ smokes(?x)\n"
    "0 EXIST ?y (friends(?x,?y) ^ ?x =/= ?y)\n0 likes(?x,?c) ^ likes(?y,?c) ^ ?x =/= ?y\n"
    "#fixweight\n0.7 cancer(?x)\nsmokes(?x) ^ friends(?x,?x) => cancer(?x).\n"
)
DBS = (
    "smokes(A)\ncancer(A)\nfriends(A,B)\nlikes(A,R)\nlikes(B,G)\n---\n"
    "friends(B,A)\nsmokes(B)\ncancer(B)\nlikes(A,Y)\nlikes(B,Y)\n---\n"
    "smokes(A)\nsmokes(B)\ncancer(A)\nfriends(A,A)\nfriends(B,A)\nlikes(A,G)\nlikes(B,R)\n"
)


@pytest.mark.parametrize("functional", [False, True])
def test_gradient_matches_finite_differences(functional: bool) -> None:
    mln = MLN.from_text(TEXT)
    dbs = read_databases(DBS, mln)
    model = ground_mln(mln, mln.collect_domains(dbs))
    blocks = model.space.blocks if functional else model.space.binary_blocks
    problem = pll_problem(model, _worlds(model, dbs), blocks)
    rng = np.random.default_rng(0)
    theta = np.where(model.hard, np.inf, rng.normal(0, 1, model.n_formulas))
    value, grad = problem.objective(theta)
    assert np.isfinite(value)
    eps = 1e-6
    for i in np.flatnonzero(~model.hard):
        step = np.zeros_like(theta)
        step[i] = eps
        numeric = (problem.objective(theta + step)[0] - problem.objective(theta - step)[0]) / (
            2 * eps
        )
        assert grad[i] == pytest.approx(numeric, rel=1e-5, abs=1e-6)


def test_pll_value_matches_direct_computation() -> None:
    mln = MLN.from_text(TEXT)
    dbs = read_databases(DBS, mln)
    model = ground_mln(mln, mln.collect_domains(dbs))
    worlds = _worlds(model, dbs)
    problem = pll_problem(model, worlds, model.space.binary_blocks)
    theta = np.where(model.hard, np.inf, np.linspace(-1, 1, model.n_formulas))
    expected = 0.0
    for world in worlds:
        for a in range(model.space.n_atoms):
            both = np.stack([world, world])
            both[0, a], both[1, a] = False, True
            lp = model.log_potential(both, theta)
            expected -= lp[int(world[a])] - np.logaddexp(lp[0], lp[1])
    assert problem.objective(theta)[0] == pytest.approx(expected, rel=1e-9)


def test_learn_fixes_weights_and_prior_shrinks() -> None:
    mln = MLN.from_text(TEXT)
    dbs = read_databases(DBS, mln)
    free = learn(mln, dbs, method="bpll")
    shrunk = learn(mln, dbs, method="pll", prior_sigma=0.5)
    fixed = [f for f in free.formulas if f.fixweight]
    assert len(fixed) == 1 and fixed[0].weight == 0.7
    assert sum(f.hard for f in free.formulas) == 1
    soft_free = np.array([f.weight for f in free.formulas if not f.fixweight and not f.hard])
    soft_shrunk = np.array([f.weight for f in shrunk.formulas if not f.fixweight and not f.hard])
    assert np.isfinite(soft_free).all() and np.abs(soft_shrunk).sum() < np.abs(soft_free).sum()
    again = MLN.from_text(free.to_text())
    np.testing.assert_array_equal(again.weights, free.weights)


def test_learn_rejects_bad_input() -> None:
    mln = MLN.from_text(TEXT)
    with pytest.raises(MLNError):
        learn(mln, [], method="bpll")
    with pytest.raises(MLNError):
        learn(mln, read_databases("0.5 smokes(A)\n", mln))
    with pytest.raises(MLNError):
        learn(mln, read_databases(DBS, mln), method="cll")


@pytest.mark.slow
@pytest.mark.parametrize("method", ["bpll", "pll"])
def test_learning_on_all_authors_worlds(data_dir, method: str) -> None:  # type: ignore[no-untyped-def]
    mln = MLN.from_file([data_dir / "predicate.txt", data_dir / "formula.txt"])
    dbs = read_databases(data_dir / "data.txt", mln)
    learnt = learn(mln, dbs, method=method)
    weights = learnt.weights
    assert len(weights) == 11_700 + 13_650 and np.isfinite(weights).all()
    assert (weights < 0).any() and (weights > 0).any()
