"""A compiled, reusable ground model with single and batched queries (the fast inference entry
point)."""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import replace
from itertools import product

import numpy as np
from numpy.typing import NDArray

from .database import Database
from .errors import MLNError, MLNEvidenceError
from .ground import GroundModel, ground_mln
from .infer.driver import (
    DEFAULT_BURN_IN,
    DEFAULT_CHAINS,
    DEFAULT_SAMPLES,
    RHAT_LIMIT,
    SampleResult,
    sample_marginals,
    warn_if_unmixed,
)
from .infer.exact import exact_marginals, solve_exact
from .infer.network import QuerySet, ReducedNetwork, prepare_evidence, reduce_network
from .logic import And, Atom, Const, Node, Not, Var, free_variables
from .model import MLN, variable_domains
from .syntax import parse_formula

__all__ = ["CompiledModel", "compile_mln", "split_queries"]

FloatArray = NDArray[np.float64]
_PRED_NAME = re.compile(r"^\s*([A-Za-z_][\w\-']*)\s*$")


def split_queries(text: str) -> list[str]:
    """Split ``"p,q(x,?y)"`` at top-level commas."""
    out: list[str] = []
    cur: list[str] = []
    depth = 0
    for ch in text:
        if ch == "," and depth == 0:
            out.append("".join(cur).strip())
            cur = []
            continue
        depth += ch == "("
        depth -= ch == ")"
        cur.append(ch)
    out.append("".join(cur).strip())
    return [q for q in out if q]


def _literals(node: Node) -> list[tuple[bool, Atom]]:
    if isinstance(node, And):
        return [lit for a in node.args for lit in _literals(a)]
    if isinstance(node, Atom):
        return [(True, node)]
    if isinstance(node, Not) and isinstance(node.arg, Atom):
        return [(False, node.arg)]
    raise MLNError("queries must be predicate names or conjunctions of (negated) atoms")


class CompiledModel:
    """An MLN grounded over fixed domains; answers queries for one or many evidence worlds."""

    def __init__(
        self, mln: MLN, domains: Mapping[str, Sequence[str]], max_groundings: int | None = None
    ) -> None:
        self.mln = mln
        self.ground: GroundModel = ground_mln(mln, domains, max_groundings)
        self.space = self.ground.space

    @property
    def atom_names(self) -> list[str]:
        return self.space.names

    def evidence(self, databases: Sequence[Database] | Database) -> FloatArray:
        """Evidence matrix ``[B, n_atoms]`` (1 true, 0 false, NaN unknown, in between soft)."""
        dbs = [databases] if isinstance(databases, Database) else list(databases)
        return self.space.evidence_matrix(dbs)

    def queries(self, queries: Sequence[str] | str | QuerySet) -> QuerySet:
        """Ground query strings: a predicate name (all its atoms) or a conjunction with ``?``
        variables."""
        if isinstance(queries, QuerySet):
            return queries
        items = split_queries(queries) if isinstance(queries, str) else list(queries)
        space = self.space
        rows: list[list[tuple[bool, int]]] = []
        names: list[str] = []
        preds: set[str] = set()
        from_pred: list[bool] = []
        for q in items:
            m = _PRED_NAME.match(q)
            if m is not None and m.group(1) in self.mln.predicates:
                pred = m.group(1)
                preds.add(pred)
                for a in space.predicate_atoms(pred):
                    rows.append([(True, int(a))])
                    names.append(space.names[a])
                    from_pred.append(True)
                continue
            lits = _literals(parse_formula(q, self.mln.grammar, "<query>"))
            node = And(tuple(a for _, a in lits))
            var_dom = variable_domains(node, self.mln.predicates)
            variables = free_variables(node)
            for values in product(*(space.domains[var_dom[v]] for v in variables)):
                binding = dict(zip(variables, values, strict=True))
                row = []
                parts = []
                for positive, atom in lits:
                    args = tuple(
                        binding[t.name] if isinstance(t, Var) else t.name
                        for t in atom.args
                        if isinstance(t, (Var, Const))
                    )
                    row.append((positive, space.atom_index(atom.pred, args)))
                    parts.append(("" if positive else "!") + f"{atom.pred}({','.join(args)})")
                    preds.add(atom.pred)
                rows.append(row)
                names.append(" ^ ".join(parts))
                from_pred.append(False)
        width = max((len(r) for r in rows), default=1)
        atoms = np.full((len(rows), width), space.TRUE, dtype=np.int64)
        signs = np.ones((len(rows), width), dtype=bool)
        for i, row in enumerate(rows):
            for j, (positive, a) in enumerate(row):
                atoms[i, j], signs[i, j] = a, positive
        return QuerySet(names, atoms, signs, frozenset(preds), np.array(from_pred, dtype=bool))

    # -- evidence → networks
    # ------------------------------------------------------------------------
    def _groups(
        self, evidence: FloatArray, qs: QuerySet, closed_world: bool
    ) -> tuple[FloatArray, list[tuple[NDArray[np.int64], ReducedNetwork]]]:
        ev = prepare_evidence(self.ground, evidence, qs.predicates, closed_world)
        hidden = np.isnan(ev) | ((ev > 0) & (ev < 1))
        masks, inverse = np.unique(hidden, axis=0, return_inverse=True)
        inverse = inverse.ravel()
        out = []
        for k, mask in enumerate(masks):
            rows = np.flatnonzero(inverse == k)
            out.append((rows, reduce_network(self.ground, ev[rows], mask)))
        return ev, out

    def _local_queries(
        self, qs: QuerySet, net: ReducedNetwork, ev: FloatArray
    ) -> tuple[NDArray[np.int64], FloatArray]:
        n = self.space.n_atoms
        local = np.full(n + 2, -1, dtype=np.int64)
        local[net.hidden] = np.arange(net.n_hidden)
        local_atoms = local[qs.atoms]
        ext = np.concatenate([ev, np.zeros((len(ev), 1)), np.ones((len(ev), 1))], axis=1)
        lit_vals = ext[:, qs.atoms] > 0.5
        known = local_atoms < 0
        factor = np.where(known[None], lit_vals == qs.signs[None], True).all(-1).astype(float)
        return local_atoms, factor

    def _check(self, evidence: FloatArray | Sequence[Database] | Database) -> FloatArray:
        if isinstance(evidence, np.ndarray):
            ev = np.asarray(evidence, dtype=float)
            if ev.ndim == 1:
                ev = ev[None]
            if ev.shape[1] != self.space.n_atoms:
                raise MLNEvidenceError(
                    f"evidence arrays need {self.space.n_atoms} columns, got {ev.shape[1]}"
                )
            return ev
        return self.evidence(evidence)

    # -- queries
    # ------------------------------------------------------------------------------------
    def query_batch(
        self,
        evidence: FloatArray | Sequence[Database],
        queries: Sequence[str] | str | QuerySet,
        closed_world: bool = True,
    ) -> FloatArray:
        """Exact probabilities ``[B, Q]`` of the (ground) queries in every evidence world.

        ``closed_world``: atoms of predicates that no query mentions and the evidence does not list
        are
        false (pracmln's closed-world option); the query predicates' unlisted atoms are unknown.
        """
        qs = self.queries(queries)
        ev = self._check(evidence)
        out = np.zeros((len(ev), len(qs.names)))
        full_ev, groups = self._groups(ev, qs, closed_world)
        for rows, net in groups:
            sol = solve_exact(net)
            local_atoms, factor = self._local_queries(qs, net, full_ev[rows])
            out[rows] = exact_marginals(sol, qs, local_atoms, factor)
        return out

    def sample(
        self,
        evidence: Database | FloatArray,
        queries: Sequence[str] | str | QuerySet,
        method: str = "gibbs",
        rng: np.random.Generator | None = None,
        seed: int | None = None,
        samples: int = DEFAULT_SAMPLES,
        burn_in: int = DEFAULT_BURN_IN,
        chains: int = DEFAULT_CHAINS,
        closed_world: bool = True,
    ) -> SampleResult:
        """Sampled probabilities ``[Q]`` of the ground queries in one evidence world, with the
        split R-hat of every query across chains (``gibbs`` or ``mcsat``; ``chains`` chains of
        ``burn_in`` + ``samples`` steps run together; ``rng`` or ``seed`` required)."""
        if method not in ("gibbs", "mcsat"):
            raise MLNError(f"unknown sampling method {method!r}; use 'gibbs' or 'mcsat'")
        qs = self.queries(queries)
        ev = self._check(evidence)
        generator = _generator(rng, seed)
        full_ev, groups = self._groups(ev[:1], qs, closed_world)
        rows, net = groups[0]
        local_atoms, factor = self._local_queries(qs, net, full_ev[rows])
        result = sample_marginals(
            net, local_atoms, qs.signs, method, generator, samples, burn_in, chains
        )
        return replace(result, probs=result.probs * factor[0])

    def query(
        self,
        evidence: Database,
        queries: Sequence[str] | str,
        method: str = "exact",
        rng: np.random.Generator | None = None,
        seed: int | None = None,
        samples: int = DEFAULT_SAMPLES,
        burn_in: int = DEFAULT_BURN_IN,
        chains: int = DEFAULT_CHAINS,
        closed_world: bool = True,
    ) -> dict[str, float]:
        """Marginals of the queries in one evidence world (``exact``, ``gibbs`` or ``mcsat``).

        Predicate queries report their atoms not given as hard evidence; samplers need ``rng`` or
        ``seed`` and warn (:class:`~graspaff.mln.infer.driver.MLNMixingWarning`) when the chains
        disagree (split R-hat above :data:`~graspaff.mln.infer.driver.RHAT_LIMIT`).
        """
        if method in ("gibbs", "mcsat"):
            results, _ = self.sample_query(
                evidence, queries, method, rng, seed, samples, burn_in, chains, closed_world
            )
            return results
        if method != "exact":
            raise MLNError(f"unknown inference method {method!r}; use 'exact', 'gibbs' or 'mcsat'")
        qs = self.queries(queries)
        ev = self._check(evidence)
        return self.report(ev, qs, self.query_batch(ev, qs, closed_world)[0], closed_world)

    def sample_query(
        self,
        evidence: Database | FloatArray,
        queries: Sequence[str] | str,
        method: str = "gibbs",
        rng: np.random.Generator | None = None,
        seed: int | None = None,
        samples: int = DEFAULT_SAMPLES,
        burn_in: int = DEFAULT_BURN_IN,
        chains: int = DEFAULT_CHAINS,
        closed_world: bool = True,
    ) -> tuple[dict[str, float], dict[str, object]]:
        """:meth:`query` by a sampler, with its diagnostics: ``{"method", "chains", "samples",
        "burn_in", "max_rhat", "rhat_limit", "mixed", "rhat": {query: split R-hat}}`` (R-hat
        ``None`` where undefined, ``"inf"`` where the chains are stuck in different states, so
        the dict is valid JSON); warns when the chains did not mix."""
        qs = self.queries(queries)
        ev = self._check(evidence)
        result = self.sample(ev, qs, method, rng, seed, samples, burn_in, chains, closed_world)
        warn_if_unmixed(result, method)
        results = self.report(ev, qs, result.probs, closed_world)
        rhat = self.report(ev, qs, result.rhat, closed_world)
        diagnostics: dict[str, object] = {
            "method": method,
            "chains": chains,
            "samples": samples,
            "burn_in": burn_in,
            "max_rhat": _json_number(result.max_rhat),
            "rhat_limit": RHAT_LIMIT,
            "mixed": result.mixed,
            "rhat": {k: _json_number(v) for k, v in rhat.items()},
        }
        return results, diagnostics

    def report(
        self, evidence: FloatArray, qs: QuerySet, probs: FloatArray, closed_world: bool = True
    ) -> dict[str, float]:
        """``{query name: probability}``, leaving out predicate atoms given as hard evidence."""
        full = prepare_evidence(self.ground, evidence, qs.predicates, closed_world)[0]
        hard_ev = ~np.isnan(full) & ((full == 0) | (full == 1))
        keep = ~(qs.from_predicate & hard_ev[qs.atoms[:, 0]])
        return {name: float(p) for name, p, k in zip(qs.names, probs, keep, strict=True) if k}


def _json_number(value: float) -> float | str | None:
    """``value``, ``None`` for NaN, ``"inf"`` for infinity (JSON has neither)."""
    if np.isnan(value):
        return None
    return "inf" if np.isinf(value) else float(value)


def _generator(rng: np.random.Generator | None, seed: int | None) -> np.random.Generator:
    if rng is not None:
        return rng
    if seed is None:
        raise MLNError("sampling inference needs an explicit rng or seed")
    return np.random.default_rng(seed)


def compile_mln(
    mln: MLN,
    domains: Mapping[str, Sequence[str]] | None = None,
    databases: Sequence[Database] = (),
    max_groundings: int | None = None,
) -> CompiledModel:
    """Ground ``mln`` once for reuse; domains default to the union of the MLN's and the databases'
    constants.  ``max_groundings``: see :func:`graspaff.mln.ground.ground_mln`."""
    if domains is None:
        domains = mln.collect_domains(databases)
    return CompiledModel(mln, domains, max_groundings)
