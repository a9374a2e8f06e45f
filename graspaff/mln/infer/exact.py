"""Exact inference on a reduced network by cutset conditioning and vectorised enumeration.

Blocks (binary atoms or functional blocks, one state each) of highest degree are moved into a cutset
``S`` until every connected component of the rest is small.  Given an assignment ``s`` of ``S`` the
components are independent, so with every configuration enumerated as an array:

    p(s) ∝ φ_S(s) · Π_c Σ_z φ_c(s, z),      p(z | s) = φ_c(s, z) / Σ_z φ_c(s, z)

and a conjunctive query ``q`` has ``P(q) = Σ_s p(s) 1_S[q](s) Π_c Σ_z p(z|s) 1_c[q](z)``.  All of it
is
evaluated for a whole batch of evidence worlds at once (their pattern weights differ, the structure
not).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import MLNInferenceError
from .network import QuerySet, ReducedNetwork

__all__ = ["ExactSolution", "exact_marginals", "solve_exact"]

BoolArray = NDArray[np.bool_]
FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

COMPONENT_LIMIT = 2**10
CUTSET_LIMIT = 2**14
JOINT_LIMIT = 2**21


def logsumexp(x: FloatArray, axis: int) -> FloatArray:
    """Plain-numpy log-sum-exp (``-inf`` where every entry is ``-inf``)."""
    m = np.max(x, axis=axis, keepdims=True)
    m = np.where(np.isfinite(m), m, 0.0)
    with np.errstate(divide="ignore"):
        return np.log(np.sum(np.exp(x - m), axis=axis)) + np.squeeze(m, axis)


@dataclass
class _Part:
    blocks: list[int]
    configs: BoolArray  # [n_s * n_z, h + 2] local worlds (S and this component set)
    patterns: IntArray
    cond: FloatArray  # [B, n_s, n_z] p(z | s)


@dataclass
class ExactSolution:
    net: ReducedNetwork
    cut: list[int]
    cut_configs: BoolArray  # [n_s, h + 2]
    cut_prob: FloatArray  # [B, n_s]
    parts: list[_Part]
    log_z: FloatArray


def _enumerate(
    blocks_states: list[BoolArray], block_atoms: list[IntArray], width: int
) -> BoolArray:
    """All joint states of the given blocks as local worlds ``[N, width]``."""
    sizes = [len(s) for s in blocks_states]
    n = int(np.prod(sizes)) if sizes else 1
    worlds = np.zeros((n, width), dtype=bool)
    worlds[:, width - 1] = True
    if sizes:
        grid = np.indices(sizes).reshape(len(sizes), -1)
        for k, (states, atoms) in enumerate(zip(blocks_states, block_atoms, strict=True)):
            worlds[:, atoms] = states[grid[k]]
    return worlds


def _cutset(adj: list[set[int]], log_states: list[float]) -> tuple[list[int], list[list[int]]]:
    cut: set[int] = set()
    while True:
        comps = _components(adj, cut)
        big = [
            c for c in comps if sum(log_states[b] for b in c) > math.log2(COMPONENT_LIMIT) + 1e-9
        ]
        if not big:
            break
        comp = max(big, key=len)
        members = set(comp)
        pick = max(comp, key=lambda b: (len(adj[b] & members), -b))
        cut.add(pick)
        if sum(log_states[b] for b in cut) > math.log2(CUTSET_LIMIT) + 1e-9:
            raise MLNInferenceError(
                "the network is too densely connected for exact inference; "
                "use method='gibbs' or 'mcsat'"
            )
    return sorted(cut), comps


def _components(adj: list[set[int]], removed: set[int]) -> list[list[int]]:
    seen = set(removed)
    comps = []
    for start in range(len(adj)):
        if start in seen:
            continue
        stack, comp = [start], []
        seen.add(start)
        while stack:
            b = stack.pop()
            comp.append(b)
            for nb in adj[b]:
                if nb not in seen:
                    seen.add(nb)
                    stack.append(nb)
        comps.append(sorted(comp))
    return comps


def solve_exact(net: ReducedNetwork) -> ExactSolution:
    """Partition function and conditional tables of ``net`` for every world of its batch."""
    blocks = net.blocks
    h = net.n_hidden
    width = h + 2
    nb = blocks.size
    n_worlds = net.weights.shape[0]
    pat_blocks = blocks.of_atom[np.minimum(net.atoms, h + 1)].reshape(
        len(net.atoms), net.atoms[0].size if len(net.atoms) else 0
    )
    used = (net.weights != 0).any(0) | net.hard.any(0)
    adj: list[set[int]] = [set() for _ in range(nb)]
    members: list[list[int]] = []
    for row in pat_blocks:
        bs = sorted({int(b) for b in row if b >= 0})
        members.append(bs)
    for u in np.flatnonzero(used):
        bs = members[u]
        for b in bs:
            adj[b].update(bs)
    for b in range(nb):
        adj[b].discard(b)
    log_states = [math.log2(int(k)) for k in blocks.nstates]
    cut, comps = _cutset(adj, log_states)
    cut_set = set(cut)
    states = [
        blocks.states[b, : blocks.nstates[b], : int((blocks.atoms[b] >= 0).sum())]
        for b in range(nb)
    ]
    atoms = [blocks.atoms[b][blocks.atoms[b] >= 0] for b in range(nb)]
    cut_configs = _enumerate([states[b] for b in cut], [atoms[b] for b in cut], width)
    n_s = len(cut_configs)
    comp_of = {b: i for i, comp in enumerate(comps) for b in comp}
    by_part: dict[int, list[int]] = {}
    for u in np.flatnonzero(used):
        outside = [b for b in members[u] if b not in cut_set]
        by_part.setdefault(comp_of[outside[0]] if outside else -1, []).append(int(u))

    def log_phi(configs: BoolArray, pats: list[int]) -> FloatArray:
        if not pats:
            return np.zeros((n_worlds, len(configs)))
        p = np.asarray(pats)
        truth = (configs[:, net.atoms[p]] == net.signs[p]).any(-1).all(-1).astype(float)
        out = net.weights[:, p] @ truth.T
        if net.hard[:, p].any():
            broken = net.hard[:, p].astype(float) @ (1.0 - truth).T
            out = np.where(broken > 0, -np.inf, out)
        return out

    total = log_phi(cut_configs, by_part.get(-1, []))
    parts = []
    for i, comp in enumerate(comps):
        comp_configs = _enumerate([states[b] for b in comp], [atoms[b] for b in comp], width)
        n_z = len(comp_configs)
        if n_s * n_z > JOINT_LIMIT:
            raise MLNInferenceError(
                "exact inference would enumerate too many states; use 'gibbs' or 'mcsat'"
            )
        joint = (cut_configs[:, None, :] | comp_configs[None, :, :]).reshape(n_s * n_z, width)
        pats = by_part.get(i, [])
        if not pats:
            cond = np.full((n_worlds, n_s, n_z), 1.0 / n_z)
            lz = np.full((n_worlds, n_s), math.log(n_z))
        else:
            lp = log_phi(joint, pats).reshape(n_worlds, n_s, n_z)
            lz = logsumexp(lp, axis=2)
            with np.errstate(invalid="ignore"):
                cond = np.nan_to_num(np.exp(lp - lz[..., None]))
        total = total + lz
        parts.append(_Part(comp, joint, np.asarray(pats, dtype=np.int64), cond))
    log_z = logsumexp(total, axis=1)
    if np.isneginf(log_z).any():
        bad = int(np.flatnonzero(np.isneginf(log_z))[0])
        raise MLNInferenceError(
            f"evidence world {bad} contradicts the hard formulas (probability 0)"
        )
    cut_prob = np.exp(total - log_z[:, None])
    return ExactSolution(net, cut, cut_configs, cut_prob, parts, log_z)


def exact_marginals(
    sol: ExactSolution, queries: QuerySet, local_atoms: IntArray, evidence_factor: FloatArray
) -> FloatArray:
    """``P(query)`` ``[B, Q]``; ``local_atoms[Q, L]`` are local ids of hidden literals, -1
    elsewhere."""
    net = sol.net
    h = net.n_hidden
    blocks = net.blocks
    in_block = np.where(local_atoms >= 0, blocks.of_atom[np.maximum(local_atoms, 0)], -1)
    cut_set = set(sol.cut)
    in_cut = np.isin(in_block, list(cut_set)) if cut_set else np.zeros_like(in_block, dtype=bool)

    def indicator(configs: BoolArray, mask: BoolArray) -> BoolArray:
        idx = np.where(mask, local_atoms, h + 1)
        sg = np.where(mask, queries.signs, True)
        return (configs[:, idx] == sg).all(-1)  # [N, Q]

    result = sol.cut_prob[:, None, :] * indicator(sol.cut_configs, in_cut).T[None].astype(float)
    for part in sol.parts:
        mask = np.isin(in_block, part.blocks)
        touched = np.flatnonzero(mask.any(-1))
        if len(touched) == 0:
            continue
        n_s = len(sol.cut_configs)
        ind = indicator(part.configs, mask)[:, touched].astype(float)
        ind = ind.reshape(n_s, -1, len(touched))
        result[:, touched] *= np.einsum("bsz,szq->bqs", part.cond, ind)
    return result.sum(-1) * evidence_factor
