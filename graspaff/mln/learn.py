"""Weight learning by (blockwise) pseudo-log-likelihood with analytic, vectorised gradients.

For every training world ``w``, block ``b`` (a binary atom, or for BPLL a functional block) and
block
state ``v`` we precompute the sparse count difference ``d[w,b,v,:] = n(x[b←v]) − n(x)``.  Then

    −log PL(θ) = Σ_w m_w Σ_b logsumexp_v (d[w,b,v,:] · θ)         (the observed state has d = 0)
    ∇         = Dᵀ p,    p = softmax over the states of each block

with ``m_w`` the multiplicity of identical worlds.  Only ground formulas that can change truth when
a
single block changes are evaluated: true formulas, and false ones whose unsatisfied clauses all
touch
the block (checked with the first unsatisfied clause and a per-skeleton bound).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import optimize, sparse
from scipy.special import logsumexp

from .database import Database
from .errors import MLNError
from .ground import BlockTable, GroundModel, extend, ground_mln
from .logic import Formula
from .model import MLN

__all__ = ["PLLProblem", "learn", "pll_problem"]

_CHUNK = 64


@contextmanager
def single_threaded_blas() -> Iterator[None]:
    """L-BFGS-B's BLAS calls on long vectors oversubscribe small shared CPUs; keep them on one
    thread."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        yield
        return
    with threadpool_limits(limits=1, user_api="blas"):
        yield


@dataclass
class PLLProblem:
    """The precomputed (B)PLL objective; ``objective(θ)`` returns value and gradient over all
    weights."""

    model: GroundModel
    deltas: sparse.csr_matrix
    hard_broken: NDArray[np.bool_]
    valid: NDArray[np.bool_]
    multiplicity: NDArray[np.float64]
    n_blocks: int
    n_states: int

    def objective(self, weights: NDArray[np.float64]) -> tuple[float, NDArray[np.float64]]:
        soft = np.where(self.model.hard, 0.0, weights)
        energy = np.asarray(self.deltas @ soft).reshape(-1, self.n_blocks, self.n_states)
        energy = np.where(self.valid, energy, -np.inf)
        lse = logsumexp(energy, axis=2)
        value = float((self.multiplicity[:, None] * lse).sum())
        prob = np.exp(energy - lse[..., None]) * self.multiplicity[:, None, None]
        grad = np.asarray(self.deltas.T @ prob.ravel()).ravel()
        grad[self.model.hard] = 0.0
        return value, grad


def _worlds(model: GroundModel, databases: Sequence[Database]) -> NDArray[np.bool_]:
    ev = model.space.evidence_matrix(databases)
    soft = (ev > 0) & (ev < 1)
    if soft.any():
        raise MLNError("soft evidence in training databases is not supported by (B)PLL learning")
    return np.nan_to_num(ev, nan=0.0) > 0.5


def _check_hard(model: GroundModel, worlds: NDArray[np.bool_]) -> None:
    """Refuse training worlds that violate a hard formula: (B)PLL would learn from a world the
    model gives probability 0."""
    if not model.hard.any():
        return
    uniq, first = np.unique(worlds, axis=0, return_index=True)
    counts = model.counts(uniq)
    hard = np.flatnonzero(model.hard)
    broken = counts[:, hard] < model.groundings[hard]
    if broken.any():
        rows = np.flatnonzero(broken.any(axis=1))
        w = int(rows[np.argmin(first[rows])])  # the earliest world that breaks one
        f = int(np.flatnonzero(broken[w])[0])
        world = int(first[w]) + 1
        raise MLNError(
            f"hard formula {model.mln.format(model.formulas[hard[f]])!r} is false in training "
            f"world {world} (counting every world of the --db files in order); a hard formula "
            "must hold in every training world: fix the world or give the formula a weight"
        )


def pll_problem(model: GroundModel, worlds: NDArray[np.bool_], blocks: BlockTable) -> PLLProblem:
    """Precompute the sparse count differences of ``model`` in ``worlds`` for ``blocks``."""
    uniq, mult = np.unique(worlds, axis=0, return_counts=True)
    obs = blocks.observed_states(uniq)
    nb, k = blocks.size, blocks.states.shape[1]
    of_atom, pos = blocks.of_atom, blocks.pos_of_atom
    rows: list[NDArray[np.int64]] = []
    cols: list[NDArray[np.int64]] = []
    vals: list[NDArray[np.int8]] = []
    ext_all = extend(uniq)
    for g in model.groups:
        bound = g.max_clauses_per_predicate
        atom_blocks = of_atom[g.atoms.reshape(g.size, -1)]
        for start in range(0, len(uniq), _CHUNK):
            ext = ext_all[start : start + _CHUNK]
            sat = (ext[:, g.atoms] == g.signs).any(-1)
            unsat = (~sat).sum(-1)
            wa, ga = np.nonzero(unsat == 0)
            trip_a = np.stack(
                [
                    np.repeat(wa, atom_blocks.shape[1]),
                    np.repeat(ga, atom_blocks.shape[1]),
                    atom_blocks[ga].ravel(),
                ],
                axis=1,
            )
            wb, gb = np.nonzero((unsat >= 1) & (unsat <= bound))
            first = np.argmax(~sat[wb, gb], axis=-1)
            first_blocks = of_atom[g.atoms[gb, first]]
            trip_b = np.stack(
                [
                    np.repeat(wb, first_blocks.shape[1]),
                    np.repeat(gb, first_blocks.shape[1]),
                    first_blocks.ravel(),
                ],
                axis=1,
            )
            trip = np.concatenate([trip_a, trip_b])
            trip = np.unique(trip[trip[:, 2] >= 0], axis=0)
            if len(trip) == 0:
                continue
            w, gi, b = trip[:, 0], trip[:, 1], trip[:, 2]
            lits = g.atoms[gi]
            current = ext[w[:, None, None], lits]
            inside = of_atom[lits] == b[:, None, None]
            state_vals = blocks.states[
                b[:, None, None, None], np.arange(k)[None, :, None, None], pos[lits][:, None]
            ]
            values = np.where(inside[:, None], state_vals, current[:, None])
            truth = (values == g.signs).any(-1).all(-1)
            wg = w + start
            base = truth[np.arange(len(trip)), obs[wg, b]]
            delta = truth.astype(np.int8) - base[:, None].astype(np.int8)
            delta[np.arange(k)[None, :] >= blocks.nstates[b][:, None]] = 0
            p_idx, v_idx = np.nonzero(delta)
            rows.append(((wg[p_idx] * nb + b[p_idx]) * k + v_idx).astype(np.int64))
            cols.append(g.fid[gi[p_idx]])
            vals.append(delta[p_idx, v_idx])
    n_rows = len(uniq) * nb * k
    d = sparse.csr_matrix(
        (
            np.concatenate(vals).astype(float) if vals else np.zeros(0),
            (
                np.concatenate(rows) if rows else np.zeros(0, int),
                np.concatenate(cols) if cols else np.zeros(0, int),
            ),
        ),
        shape=(n_rows, model.n_formulas),
    )
    d.sum_duplicates()
    hard_cols = np.flatnonzero(model.hard)
    broken = np.zeros(n_rows, dtype=bool)
    if len(hard_cols):
        broken = np.asarray((d[:, hard_cols] < 0).sum(axis=1)).ravel() > 0
    valid = (np.arange(k)[None, None, :] < blocks.nstates[None, :, None]) & ~broken.reshape(
        len(uniq), nb, k
    )
    return PLLProblem(model, d, broken, valid, mult.astype(float), nb, k)


def learn(
    mln: MLN,
    databases: Sequence[Database],
    method: str = "bpll",
    prior_sigma: float | None = None,
    maxiter: int = 500,
    tol: float = 1e-7,
    max_groundings: int | None = None,
) -> MLN:
    """Learn formula weights from training databases (closed world: unlisted atoms are false).

    ``method``: ``"pll"`` (each ground atom conditioned on all others) or ``"bpll"`` (each
    functional
    block conditioned on all others; identical to PLL when no predicate is functional).
    ``prior_sigma``: standard deviation of a zero-mean Gaussian prior on the weights (``None``:
    none).
    Templates are expanded over the union of declared, formula and database domains; ``#fixweight``
    and hard formulas keep their weights.  Returns a new MLN with the expanded formulas and domains.
    """
    if method not in ("pll", "bpll"):
        raise MLNError(f"unknown learning method {method!r}; use 'pll' or 'bpll'")
    if not databases:
        raise MLNError("learning needs at least one database")
    if prior_sigma is not None and not prior_sigma > 0:
        raise MLNError("prior_sigma must be positive")
    if maxiter < 1:
        raise MLNError(f"maxiter must be at least 1, got {maxiter}")
    domains = mln.collect_domains(databases)
    model = ground_mln(mln, domains, max_groundings)
    worlds = _worlds(model, databases)
    _check_hard(model, worlds)
    blocks = model.space.blocks if method == "bpll" else model.space.binary_blocks
    problem = pll_problem(model, worlds, blocks)
    free = np.flatnonzero(~model.fixed)
    start = np.where(model.hard, 0.0, model.weights)
    weights = start.copy()
    if len(free):
        inv_var = 0.0 if prior_sigma is None else 1.0 / prior_sigma**2

        def fun(theta: NDArray[np.float64]) -> tuple[float, NDArray[np.float64]]:
            full = start.copy()
            full[free] = theta
            value, grad = problem.objective(full)
            return value + 0.5 * inv_var * float(theta @ theta), grad[free] + inv_var * theta

        with single_threaded_blas():
            result = optimize.minimize(
                fun,
                start[free],
                jac=True,
                method="L-BFGS-B",
                options={"maxiter": maxiter, "ftol": tol, "gtol": 1e-6},
            )
        weights[free] = result.x
    weights = np.where(model.hard, np.inf, weights)
    formulas = [
        Formula(f.body, float(w), f.fixweight) for f, w in zip(model.formulas, weights, strict=True)
    ]
    return mln.copy(formulas=formulas, domains=domains)
