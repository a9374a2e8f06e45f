from __future__ import annotations

import numpy as np
import pytest

from graspaff.mln import (
    MLN,
    Database,
    MLNEvidenceError,
    MLNInferenceError,
    compile_mln,
    infer,
    read_databases,
)

from .helpers import brute_marginals

PREDS = (
    "person = {A, B}\ncolor = {R, G}\nsmokes(person)\ncancer(person)\n"
    "friends(person, person)\nlikes(person, color!)\n"
)


def random_mln(rng: np.random.Generator) -> MLN:
    """A small MLN with implications, equivalences, equality, EXIST and a functional predicate."""
    w = rng.normal(0.0, 1.0, size=6).round(3)
    text = PREDS + (
        f"{w[0]} smokes(?x) => cancer(?x)\n"
        f"{w[1]} friends(?x,?y) ^ ?x =/= ?y => (smokes(?x) <=> smokes(?y))\n"
        f"{w[2]} EXIST ?y (friends(?x,?y) ^ ?x =/= ?y)\n"
        f"{w[3]} likes(?x,R) ^ smokes(?x)\n"
        f"{w[4]} likes(?x,+?c) ^ likes(?y,+?c) ^ friends(?x,?y)\n"
        f"{w[5]} cancer(?x) v !smokes(?x) v friends(?x,?x)\n"
    )
    return MLN.from_text(text)


def evidence() -> Database:
    return Database.from_atoms(["friends(A,B)", "!friends(B,B)", "smokes(A)", "likes(B,G)"])


QUERIES = ["smokes", "cancer", "friends", "likes"]


def reference(mln: MLN, db: Database, names: list[str]) -> np.ndarray:
    return brute_marginals(mln, db, [[(n, True)] for n in names])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_exact_matches_brute_force(seed: int) -> None:
    mln = random_mln(np.random.default_rng(seed))
    db = evidence()
    result = infer(mln, db, QUERIES, closed_world=False)
    assert "smokes(A)" not in result  # hard evidence is not reported for predicate queries
    np.testing.assert_allclose(list(result.values()), reference(mln, db, list(result)), atol=1e-10)


def test_conjunctive_queries_match_brute_force() -> None:
    mln = random_mln(np.random.default_rng(3))
    db = evidence()
    result = infer(
        mln, db, ["smokes(?x) ^ !cancer(?x)", "likes(A,?c) ^ likes(B,?c)"], closed_world=False
    )
    assert len(result) == 4
    conj = []
    for name in result:
        lits = []
        for part in name.split(" ^ "):
            lits.append((part.lstrip("!"), not part.startswith("!")))
        conj.append(lits)
    np.testing.assert_allclose(list(result.values()), brute_marginals(mln, db, conj), atol=1e-10)


def test_soft_evidence_matches_brute_force() -> None:
    mln = random_mln(np.random.default_rng(4))
    db = evidence()
    db.evidence[("cancer", ("B",))] = 0.8
    result = infer(mln, db, ["cancer", "smokes"], closed_world=False)
    np.testing.assert_allclose(list(result.values()), reference(mln, db, list(result)), atol=1e-10)


def test_hard_formula_and_contradiction() -> None:
    mln = MLN.from_text(PREDS + "smokes(?x) => cancer(?x).\n0.5 smokes(?x)\n")
    db = Database.from_atoms(["smokes(A)"])
    result = infer(mln, db, ["cancer"], closed_world=False)
    assert result["cancer(A)"] == pytest.approx(1.0)
    with pytest.raises(MLNInferenceError):
        infer(mln, Database.from_atoms(["smokes(A)", "!cancer(A)"]), ["cancer"], closed_world=False)


def test_functional_block_evidence_closure() -> None:
    mln = MLN.from_text(PREDS + "1 likes(?x,R)\n")
    result = infer(mln, Database.from_atoms(["likes(A,G)"]), ["likes"])
    assert result["likes(B,R)"] == pytest.approx(np.e / (np.e + 1))
    assert "likes(A,R)" not in result  # closed by the functional constraint
    with pytest.raises(MLNEvidenceError):
        infer(mln, Database.from_atoms(["likes(A,G)", "likes(A,R)"]), ["likes"])


def test_closed_world_for_non_query_predicates() -> None:
    mln = MLN.from_text(PREDS + "2 smokes(?x) => cancer(?x)\n")
    result = infer(mln, Database(), ["cancer"])
    assert result["cancer(A)"] == pytest.approx(0.5)


def test_batch_equals_single_queries() -> None:
    mln = random_mln(np.random.default_rng(5))
    worlds = [
        evidence(),
        Database.from_atoms(["smokes(B)"]),
        Database.from_atoms(["!smokes(B)", "likes(A,R)", "0.3 cancer(A)"]),
    ]
    model = compile_mln(mln, databases=worlds)
    batch = model.query_batch(worlds, ["cancer", "smokes(?x) ^ cancer(?x)"], closed_world=False)
    names = model.queries(["cancer", "smokes(?x) ^ cancer(?x)"]).names
    for row, db in zip(batch, worlds, strict=True):
        single = model.query(db, ["cancer", "smokes(?x) ^ cancer(?x)"], closed_world=False)
        for name, p in zip(names, row, strict=True):
            if name in single:
                assert p == pytest.approx(single[name], abs=1e-12)


def test_unknown_constant_in_evidence() -> None:
    mln = MLN.from_text(PREDS + "1 smokes(?x)\n")
    model = compile_mln(mln)
    with pytest.raises(MLNEvidenceError, match="unknown constant 'Z'"):
        model.evidence([Database.from_atoms(["smokes(Z)"])])


def test_samplers_need_explicit_randomness() -> None:
    mln = random_mln(np.random.default_rng(0))
    with pytest.raises(Exception, match="rng or seed"):
        infer(mln, evidence(), ["cancer"], method="gibbs")


# Tolerances: with 8 chains x 4000 samples a marginal's Monte-Carlo standard error is at most
# 0.5/sqrt(n_eff); the small networks below mix within a few steps (n_eff > 2000), so the standard
# error is < 0.011 and 0.04 is a > 3.5-sigma bound even after taking the max over ~10 atoms.
@pytest.mark.slow
@pytest.mark.parametrize("method", ["gibbs", "mcsat"])
@pytest.mark.parametrize("seed", [0, 1])
def test_samplers_match_exact(method: str, seed: int) -> None:
    mln = random_mln(np.random.default_rng(seed))
    db = evidence()
    exact = infer(mln, db, QUERIES, closed_world=False)
    approx = infer(
        mln,
        db,
        QUERIES,
        method=method,
        seed=seed,
        samples=4000,
        burn_in=200,
        chains=8,
        closed_world=False,
    )
    error = max(abs(exact[k] - approx[k]) for k in exact)
    assert error < 0.04, error


@pytest.mark.slow
def test_sampler_with_hard_formulas_matches_exact() -> None:
    mln = MLN.from_text(
        PREDS + "smokes(?x) => cancer(?x).\n1.5 smokes(?x)\n-1 cancer(?x) ^ friends(?x,?x)\n"
    )
    db = Database.from_atoms(["friends(A,A)"])
    exact = infer(mln, db, ["smokes", "cancer"], closed_world=False)
    for method in ("gibbs", "mcsat"):
        approx = infer(
            mln,
            db,
            ["smokes", "cancer"],
            method=method,
            rng=np.random.default_rng(7),
            samples=3000,
            chains=8,
            closed_world=False,
        )
        assert max(abs(exact[k] - approx[k]) for k in exact) < 0.04


def test_authors_query_world(data_dir) -> None:  # type: ignore[no-untyped-def]
    mln = MLN.from_file(data_dir / "learnt_mln.mln")
    world = read_databases(data_dir / "inference_data.txt", mln)[0]
    # query.txt lists hasAffordance(x,x) / graspRegion(x,x): one line per queried predicate
    preds = [
        line.split("(")[0].strip()
        for line in (data_dir / "query.txt").read_text().splitlines()
        if line.strip()
    ]
    assert preds == ["hasAffordance", "graspRegion"]
    query_world = world.without(preds)
    result = infer(mln, query_world, preds)
    assert len(result) == 13 + 6
    aff = [p for k, p in result.items() if k.startswith("hasAffordance")]
    reg = [p for k, p in result.items() if k.startswith("graspRegion")]
    assert all(0.43 < p < 0.5 for p in aff)  # README: ~0.496 for every affordance
    assert all(0.003 < p < 0.006 for p in reg)  # README: ~0.004 for every region
    pairs = infer(mln, query_world, ["hasAffordance(x,?a) ^ graspRegion(x,?g)"])
    assert len(pairs) == 78 and "hasAffordance(x,to_pour) ^ graspRegion(x,1)" in pairs
    gibbs = infer(mln, query_world, preds, method="gibbs", seed=0, samples=300, chains=4)
    assert max(abs(gibbs[k] - result[k]) for k in result) < 0.1
