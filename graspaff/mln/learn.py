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
from .errors import MLNError, MLNEvidenceError
from .ground import BlockTable, FormulaGroup, GroundModel, extend, ground_mln
from .logic import Formula, Var, atoms_of
from .model import MLN, variable_domains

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


def _present_constants(
    mln: MLN, model: GroundModel, databases: Sequence[Database]
) -> NDArray[np.bool_] | None:
    """Which constants (numbered as in ``AtomSpace.const_offset``) exist in each training world
    ``[W, n_consts]``, as pracmln grounds each world over its own domains: the MLN's declared and
    formula constants, every value of a template variable's domain, and the constants the world's
    database declares or mentions.  ``None`` when every constant exists in every world."""
    space = model.space
    known = mln.collect_domains()
    full: set[str] = set()
    for f in mln.formulas:
        var_dom = variable_domains(f.body, mln.predicates)
        full.update(
            var_dom[t.name]
            for a in atoms_of(f.body)
            for t in a.args
            if isinstance(t, Var) and t.plus
        )
    out = np.ones((len(databases), space.n_consts), dtype=bool)
    for w, db in enumerate(databases):
        consts = {d: set(v) for d, v in known.items()}
        for d, values in db.domains.items():
            consts.setdefault(d, set()).update(values)
        for pred, args in db.evidence:
            for c, d in zip(args, mln.predicates[pred].domains, strict=True):
                consts.setdefault(d, set()).add(c)
        for d, domain in space.domains.items():
            if d not in full:
                here = consts.get(d, set())
                start = space.const_offset[d]
                out[w, start : start + len(domain)] = [v in here for v in domain]
    return None if out.all() else out


def _present_atoms(
    mln: MLN, model: GroundModel, databases: Sequence[Database]
) -> NDArray[np.bool_] | None:
    """Which ground atoms exist in each training world ``[W, n_atoms]``: those whose constants
    all exist there (:func:`_present_constants`).  ``None`` when every atom exists in every
    world."""
    consts = _present_constants(mln, model, databases)
    if consts is None:
        return None
    space = model.space
    out = np.ones((len(databases), space.n_atoms), dtype=bool)
    for p, decl in enumerate(space.predicates):
        grid = np.indices(space.shapes[p]).reshape(len(decl.domains), -1)
        lo, hi = int(space.offsets[p]), int(space.offsets[p + 1])
        for k, d in enumerate(decl.domains):
            out[:, lo:hi] &= consts[:, space.const_offset[d] + grid[k]]
    return None if out.all() else out


def _extend_constants(constants: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Constant presence with the pad column ``n_consts`` counted as present."""
    return np.concatenate([constants, np.ones((len(constants), 1), dtype=bool)], axis=1)


def _literal_truth(
    g: FormulaGroup, ext: NDArray[np.bool_], consts: NDArray[np.bool_] | None
) -> NDArray[np.bool_]:
    """Truth ``[W, G, C, L]`` of every literal of ``g`` in worlds ``ext``; with the worlds'
    constants (``consts``, extended), a literal an ``EXIST`` expansion made over a constant the
    world lacks takes its ``bound_truth`` (that copy of the ``EXIST`` body no longer counts)."""
    lit = np.asarray(ext[:, g.atoms] == g.signs, dtype=bool)
    forced = _forced_literals(g, consts)
    if forced is None:
        return lit
    mask, value = forced
    return np.asarray(np.where(mask[:, None], value[:, None], lit), dtype=bool)


def _forced_literals(
    g: FormulaGroup, consts: NDArray[np.bool_] | None
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]] | None:
    """Which literals ``[W, C, L]`` of ``g`` are over an ``EXIST`` constant the world lacks,
    and their truth there (set by the outermost such ``EXIST``); ``None`` if none can be."""
    if g.bound is None or g.bound_truth is None or consts is None:
        return None
    missing = ~consts[:, g.bound]
    first = missing.argmax(-1)[..., None]
    value = np.take_along_axis(np.broadcast_to(g.bound_truth, missing.shape), first, -1)[..., 0]
    return np.asarray(missing.any(-1), dtype=bool), np.asarray(value, dtype=bool)


def _grounded(
    g: FormulaGroup,
    rows: NDArray[np.int64],
    worlds: NDArray[np.int64],
    present: NDArray[np.bool_],
    consts: NDArray[np.bool_] | None,
) -> NDArray[np.bool_]:
    """Whether ground formulas ``rows`` of ``g`` exist in ``worlds`` (pairwise; ``present``
    and ``consts`` extended): all their free variables' constants exist there, which for a
    formula without ``EXIST`` is all its atoms."""
    if g.free is not None and consts is not None:
        return np.asarray(consts[worlds[:, None], g.free[rows]].all(-1), dtype=bool)
    return np.asarray(present[worlds[:, None, None], g.atoms[rows]].all(axis=(1, 2)), dtype=bool)


def _extend_present(present: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Presence with the constant FALSE/TRUE columns counted as present."""
    return np.concatenate([present, np.ones((len(present), 2), dtype=bool)], axis=1)


def _labels(databases: Sequence[Database]) -> list[str]:
    """How messages name each training world (file and world number in it)."""
    return [db.label or f"training world {i + 1}" for i, db in enumerate(databases)]


def _check_hard(
    model: GroundModel,
    worlds: NDArray[np.bool_],
    present: NDArray[np.bool_],
    labels: Sequence[str],
    constants: NDArray[np.bool_] | None = None,
) -> None:
    """Refuse training worlds that violate a hard formula: (B)PLL would learn from a world the
    model gives probability 0.  Ground formulas a world lacks (see :func:`_grounded`) are not
    checked."""
    if not model.hard.any():
        return
    n = worlds.shape[1]
    parts = [worlds, present] if constants is None else [worlds, present, constants]
    keys, first = np.unique(np.concatenate(parts, axis=1), axis=0, return_index=True)
    first_bad: tuple[int, int] | None = None  # (place in the input, formula)
    for start in range(0, len(keys), _CHUNK):
        chunk = keys[start : start + _CHUNK]
        ext, pres = extend(chunk[:, :n]), _extend_present(chunk[:, n : 2 * n])
        consts = None if constants is None else _extend_constants(chunk[:, 2 * n :])
        for g in model.groups:
            rows = np.flatnonzero(model.hard[g.fid])
            if len(rows) == 0:
                continue
            truth = _literal_truth(g, ext, consts)[:, rows].any(-1).all(-1)
            pairs = np.arange(len(chunk))
            exists = np.stack(
                [_grounded(g, rows, np.full(len(rows), w), pres, consts) for w in pairs]
            )
            broken = exists & ~truth
            bad = np.flatnonzero(broken.any(axis=1))
            if len(bad) == 0:
                continue
            w = int(bad[np.argmin(first[start + bad])])
            place = int(first[start + w])
            if first_bad is None or place < first_bad[0]:
                first_bad = (place, int(g.fid[rows[np.flatnonzero(broken[w])[0]]]))
    if first_bad is not None:
        w, f = first_bad
        raise MLNError(
            f"{labels[w]}: hard formula {model.mln.format(model.formulas[f])!r} is false in this "
            "training world; a hard formula must hold in every training world: fix the world or "
            "give the formula a weight"
        )


def _observed_states(
    model: GroundModel,
    blocks: BlockTable,
    worlds: NDArray[np.bool_],
    present: NDArray[np.bool_],
    labels: Sequence[str],
    order: NDArray[np.int64],
) -> tuple[NDArray[np.int64], NDArray[np.bool_], NDArray[np.bool_]]:
    """Observed state of every block ``[W, nb]``, which states exist ``[W, nb, k]`` and which
    blocks exist at all ``[W, nb]``; a block that exists but has no admissible observed state
    (e.g. a functional block without a true atom) is an error naming world and atoms (the
    world first in ``order``, the worlds' places in the input)."""
    n = worlds.shape[1]
    idx = np.where(blocks.atoms < 0, n, blocks.atoms)
    ext = np.concatenate([worlds, np.zeros((len(worlds), 1), dtype=bool)], axis=1)
    pres = np.concatenate([present, np.ones((len(present), 1), dtype=bool)], axis=1)
    vals, here = ext[:, idx], pres[:, idx]
    k = blocks.states.shape[1]
    in_range = np.arange(k)[None, :] < blocks.nstates[:, None]
    state_exists = (~blocks.states[None] | here[:, :, None, :]).all(-1) & in_range[None]
    block_exists = (here & (blocks.atoms >= 0)[None]).any(-1)
    match = (vals[:, :, None, :] == blocks.states[None]).all(-1) & state_exists
    ok = match.any(-1) | ~block_exists
    if not ok.all():
        bad = np.argwhere(~ok)
        w, b = bad[np.argmin(order[bad[:, 0]])]
        members = blocks.atoms[b][blocks.atoms[b] >= 0]
        names = [model.space.names[a] for a in members]
        true = [model.space.names[a] for a in members if ext[w, a]]
        kind = "at most one" if blocks.nstates[b] > len(names) else "exactly one"
        raise MLNEvidenceError(
            f"{labels[w]}: the functional block {{{', '.join(names)}}} needs {kind} true atom, "
            f"this training world has {len(true)}"
            + (f" ({', '.join(true)})" if true else "")
            + "; list its true value in the world, or leave the entity out of that world"
        )
    return match.argmax(-1), state_exists, block_exists


def pll_problem(
    model: GroundModel,
    worlds: NDArray[np.bool_],
    blocks: BlockTable,
    present: NDArray[np.bool_] | None = None,
    labels: Sequence[str] | None = None,
    constants: NDArray[np.bool_] | None = None,
) -> PLLProblem:
    """Precompute the sparse count differences of ``model`` in ``worlds`` for ``blocks``.

    ``present[w, a]``: whether atom ``a`` exists in world ``w`` (default: all); ground formulas
    over a missing atom and blocks without any existing atom take no part in that world's
    pseudo-likelihood, as in pracmln's per-world grounding.  With ``constants[w, c]`` (which
    constants exist, see :func:`_present_constants`) an ``EXIST`` is taken over the constants the
    world has, and only ground formulas with a missing free-variable constant drop out.
    ``labels`` name the worlds in messages."""
    n = worlds.shape[1]
    partial = present is not None and not present.all()
    if present is None:
        present = np.ones_like(worlds)
    if labels is None:
        labels = [f"training world {i + 1}" for i in range(len(worlds))]
    parts = [worlds, present] if constants is None else [worlds, present, constants]
    keys, first, mult = np.unique(
        np.concatenate(parts, axis=1), axis=0, return_index=True, return_counts=True
    )
    uniq, pres = keys[:, :n], keys[:, n : 2 * n]
    consts_all = None if constants is None else _extend_constants(keys[:, 2 * n :])
    obs, state_exists, block_exists = _observed_states(
        model, blocks, uniq, pres, [labels[i] for i in first], first
    )
    pres_ext = _extend_present(pres)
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
            consts = None if consts_all is None else consts_all[start : start + _CHUNK]
            sat = np.asarray(_literal_truth(g, ext, consts).any(-1), dtype=bool)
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
            if partial and len(trip):
                trip = trip[_grounded(g, trip[:, 1], trip[:, 0] + start, pres_ext, consts_all)]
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
            lit = values == g.signs
            forced = _forced_literals(g, consts)
            if forced is not None:
                lit = np.where(forced[0][w][:, None], forced[1][w][:, None], lit)
            truth = lit.any(-1).all(-1)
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
    valid = state_exists & ~broken.reshape(len(uniq), nb, k)
    # A block a world lacks keeps only its (arbitrary) observed state: it adds 0 to the objective.
    only_obs = np.arange(k)[None, None, :] == obs[:, :, None]
    valid = np.where(block_exists[:, :, None], valid, only_obs)
    return PLLProblem(model, d, broken, valid, mult.astype(float), nb, k)


def learn(
    mln: MLN,
    databases: Sequence[Database],
    method: str = "bpll",
    prior_sigma: float | None = None,
    maxiter: int = 500,
    tol: float = 1e-7,
    max_groundings: int | None = None,
    initial: MLN | None = None,
) -> MLN:
    """Learn formula weights from training databases (closed world: unlisted atoms are false).

    ``method``: ``"pll"`` (each ground atom conditioned on all others) or ``"bpll"`` (each
    functional block conditioned on all others; identical to PLL when no predicate is
    functional).  ``prior_sigma``: standard deviation of a zero-mean Gaussian prior on the weights
    (``None``: none).  Templates are expanded over the union of declared, formula and database
    domains; each world is scored over its own constants, as pracmln grounds it (an entity a
    world does not mention has no atoms there).  The optimiser starts from weight 0, as pracmln
    does, or from the weights of ``initial`` (an MLN with the same formulas, e.g. ``mln``
    itself); ``#fixweight`` and hard formulas keep their weights.  Returns a new MLN with the
    expanded formulas and domains.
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
    present = _present_atoms(mln, model, databases)
    constants = None if present is None else _present_constants(mln, model, databases)
    labels = _labels(databases)
    _check_hard(
        model, worlds, np.ones_like(worlds) if present is None else present, labels, constants
    )
    blocks = model.space.blocks if method == "bpll" else model.space.binary_blocks
    problem = pll_problem(model, worlds, blocks, present, labels, constants)
    free = np.flatnonzero(~model.fixed)
    start = np.where(model.hard, 0.0, model.weights)
    if initial is None:
        start[free] = 0.0
    else:
        start[free] = _initial_weights(initial, model)[free]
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


def _initial_weights(initial: MLN, model: GroundModel) -> NDArray[np.float64]:
    """The weights of ``initial``'s formulas, expanded over the model's domains like its own."""
    expanded = initial.expand(model.space.domains)
    if [f.body for f in expanded] != [f.body for f in model.formulas]:
        raise MLNError(
            f"the initial weights' MLN expands to {len(expanded)} formulas that differ from the "
            f"{len(model.formulas)} being learnt; give an MLN with the same formulas in the "
            "same order"
        )
    return np.array([0.0 if f.hard else f.weight for f in expanded], dtype=float)
