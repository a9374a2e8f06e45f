"""Evidence handling and reduction of a ground model to the network over the hidden atoms.

Worlds of a batch that share the set of hidden atoms share one :class:`ReducedNetwork`: every ground
formula touching a hidden atom is simplified by the evidence (clauses satisfied by evidence become
TRUE, false evidence literals are dropped, formulas falsified or satisfied by evidence vanish) into
a
*pattern* over hidden atoms.  Patterns are canonicalised and merged, so the network has one weight
per
world and pattern: ``weights[B, U]`` (soft, summed) and ``hard[B, U]``.
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import MLNEvidenceError, MLNInferenceError
from ..ground import BlockTable, GroundModel

__all__ = ["QuerySet", "ReducedNetwork", "prepare_evidence", "reduce_network"]

IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]
FloatArray = NDArray[np.float64]

_CHUNK = 256


@dataclass(frozen=True)
class QuerySet:
    """Ground conjunctive queries: ``atoms[Q, L]`` (global ids, pad = TRUE) and ``signs[Q, L]``."""

    names: list[str]
    atoms: IntArray
    signs: BoolArray
    predicates: frozenset[str]
    from_predicate: BoolArray


def prepare_evidence(
    model: GroundModel, evidence: FloatArray, query_predicates: Collection[str], closed_world: bool
) -> FloatArray:
    """Apply the closed-world assumption to non-query predicates and close functional blocks.

    ``!``-functional predicates are exempt from the closed-world assumption (all-false is
    impossible).
    In a functional block a true atom makes the others false; a ``!`` block with one open atom and
    the
    rest false forces it true; a ``!`` block with every atom false, or two true atoms, is an error.
    """
    space = model.space
    ev = np.array(evidence, dtype=float, copy=True)
    if closed_world:
        qp = {space.pred_index[p] for p in query_predicates}
        qp |= {i for i, p in enumerate(space.predicates) if p.functional is not None and not p.soft}
        cwa = ~np.isin(space.atom_pred, list(qp))
        ev[:, cwa] = np.where(np.isnan(ev[:, cwa]), 0.0, ev[:, cwa])
    blocks = space.blocks
    multi = (
        blocks.atoms[:, 1:].max(axis=1) >= 0
        if blocks.atoms.shape[1] > 1
        else np.zeros(blocks.size, bool)
    )
    if not multi.any():
        return ev
    atoms = blocks.atoms[multi]
    exactly = blocks.nstates[multi] == (atoms >= 0).sum(1)
    ext = np.concatenate([ev, np.zeros((ev.shape[0], 1))], axis=1)
    idx = np.where(atoms < 0, space.n_atoms, atoms)
    vals = ext[:, idx]
    pad = (atoms < 0)[None]
    true = (vals == 1.0) & ~pad
    n_true = true.sum(-1)
    if (n_true > 1).any():
        b, k = np.argwhere(n_true > 1)[0]
        raise MLNEvidenceError(
            f"evidence {b} makes two atoms of a functional block true: {_names(model, atoms[k])}"
        )
    openv = (np.isnan(vals) | ((vals > 0) & (vals < 1))) & ~pad
    close = (n_true == 1)[..., None] & np.isnan(vals) & ~pad
    n_open = openv.sum(-1)
    dead = exactly[None] & (n_true == 0) & (n_open == 0)
    if dead.any():
        b, k = np.argwhere(dead)[0]
        raise MLNEvidenceError(
            f"evidence {b} makes every atom of a functional block false: {_names(model, atoms[k])}"
        )
    force = (
        exactly[None, :, None]
        & (n_true == 0)[..., None]
        & (n_open == 1)[..., None]
        & np.isnan(vals)
    )
    vals = np.where(close, 0.0, np.where(force, 1.0, vals))
    rows = np.repeat(np.arange(ev.shape[0]), idx.size)
    ext[rows, np.tile(idx.ravel(), ev.shape[0])] = vals.reshape(-1)
    return ext[:, :-1]


def _names(model: GroundModel, atoms: IntArray) -> str:
    return ", ".join(model.space.names[a] for a in atoms if a >= 0)


@dataclass
class ReducedNetwork:
    """The ground network over ``hidden`` atoms (local ids ``0..h-1``; ``h`` = FALSE, ``h+1`` =
    TRUE)."""

    hidden: IntArray
    blocks: BlockTable
    atoms: IntArray
    signs: BoolArray
    weights: FloatArray
    hard: BoolArray

    @property
    def n_hidden(self) -> int:
        return len(self.hidden)

    def truth(self, worlds: BoolArray) -> BoolArray:
        """Pattern truth ``[N, U]`` for local worlds ``[N, h + 2(+)]``."""
        return (worlds[:, self.atoms] == self.signs).any(-1).all(-1)


def _hidden_blocks(model: GroundModel, hidden: IntArray) -> BlockTable:
    blocks = model.space.blocks
    local = np.full(model.space.n_atoms, -1, dtype=np.int64)
    local[hidden] = np.arange(len(hidden))
    groups: list[tuple[list[int], str]] = []
    for b in np.unique(blocks.of_atom[hidden]):
        members = blocks.atoms[b][blocks.atoms[b] >= 0]
        inside = local[members]
        inside = inside[inside >= 0].tolist()
        if len(members) == 1:
            groups.append((inside, "binary"))
        else:
            exactly = blocks.nstates[b] == len(members)
            groups.append((inside, "one" if exactly else "atmost"))
    return BlockTable.build(groups, len(hidden))


def reduce_network(
    model: GroundModel, evidence: FloatArray, hidden_mask: BoolArray
) -> ReducedNetwork:
    """Reduce ``model`` by evidence worlds ``[B, n]`` that all hide exactly the atoms in
    ``hidden_mask``.

    Soft evidence ``0 < p < 1`` on a hidden atom adds a unit factor of weight ``log(p / (1 − p))``.
    """
    space = model.space
    n = space.n_atoms
    hidden = np.flatnonzero(hidden_mask)
    h = len(hidden)
    local = np.full(n + 2, -1, dtype=np.int64)
    local[hidden] = np.arange(h)
    local[n], local[n + 1] = h, h + 1
    hid_ext = np.concatenate([hidden_mask, [False, False]])
    values = np.concatenate(
        [
            np.nan_to_num(evidence, nan=0.0) > 0.5,
            np.zeros((len(evidence), 1), bool),
            np.ones((len(evidence), 1), bool),
        ],
        axis=1,
    )
    false_code, true_code = 2 * h + 1, 2 * (h + 1) + 1
    c_max = max((g.atoms.shape[1] for g in model.groups), default=1)
    l_max = max((g.atoms.shape[2] for g in model.groups), default=1)
    true_clause = np.full(l_max, false_code, dtype=np.int64)
    true_clause[0] = true_code
    codes: list[IntArray] = []
    worlds: list[IntArray] = []
    weights: list[FloatArray] = []
    hards: list[BoolArray] = []
    impossible = np.zeros(len(evidence), dtype=bool)
    for g in model.groups:
        hid = hid_ext[g.atoms]
        hard_rows = np.flatnonzero(model.hard[g.fid])
        if len(hard_rows):
            h_lits, h_hid = g.atoms[hard_rows], hid[hard_rows]
            for start in range(0, len(values), _CHUNK):
                ev = values[start : start + _CHUNK]
                dead = ~(((ev[:, h_lits] == g.signs) & ~h_hid).any(-1) | h_hid.any(-1))
                impossible[start : start + _CHUNK] |= dead.any((1, 2))
        sel = np.flatnonzero(hid.any((1, 2)))
        if len(sel) == 0:
            continue
        lits, hsel = g.atoms[sel], hid[sel]
        clause_hidden = hsel.any(-1)
        n_c, n_l = g.atoms.shape[1:]
        for start in range(0, len(values), _CHUNK):
            ev = values[start : start + _CHUNK]
            ev_sat = ((ev[:, lits] == g.signs) & ~hsel).any(-1)
            active = (ev_sat | clause_hidden).all(-1) & ~ev_sat.all(-1)
            bi, gi = np.nonzero(active)
            if len(bi) == 0:
                continue
            code = np.where(hsel[gi], local[lits[gi]] * 2 + g.signs, false_code)
            full = np.full((len(bi), c_max, l_max), false_code, dtype=np.int64)
            full[:, :, 0] = true_code
            full[:, :n_c, :n_l] = np.where(ev_sat[bi, gi][..., None], true_clause[:n_l], code)
            codes.append(_canonical(full, 2 * (h + 2)))
            worlds.append(bi + start)
            fid = g.fid[sel[gi]]
            weights.append(np.where(model.hard[fid], 0.0, model.weights[fid]))
            hards.append(model.hard[fid])
    soft = (evidence > 0) & (evidence < 1) & hidden_mask[None]
    sb, sa = np.nonzero(soft)
    if len(sb):
        full = np.full((len(sb), c_max, l_max), false_code, dtype=np.int64)
        full[:, :, 0] = true_code
        full[:, 0, 0] = local[sa] * 2 + 1
        p = evidence[sb, sa]
        codes.append(_canonical(full, 2 * (h + 2)))
        worlds.append(sb)
        weights.append(np.log(p / (1 - p)))
        hards.append(np.zeros(len(sb), bool))
    n_worlds = len(evidence)
    if codes:
        flat = np.concatenate(codes).reshape(-1, c_max * l_max)
        uniq, inverse = _unique_rows(flat, 2 * (h + 2))
        wts = np.zeros((n_worlds, len(uniq)))
        hard = np.zeros((n_worlds, len(uniq)), dtype=bool)
        wi = np.concatenate(worlds)
        np.add.at(wts, (wi, inverse), np.concatenate(weights))
        hard[wi[np.concatenate(hards)], inverse[np.concatenate(hards)]] = True
        uniq = uniq.reshape(-1, c_max, l_max)
    else:
        uniq = np.zeros((0, c_max, l_max), dtype=np.int64)
        wts = np.zeros((n_worlds, 0))
        hard = np.zeros((n_worlds, 0), dtype=bool)
    if impossible.any():
        raise MLNInferenceError(
            f"evidence world {int(np.flatnonzero(impossible)[0])} violates a hard formula"
        )
    return ReducedNetwork(
        hidden, _hidden_blocks(model, hidden), uniq // 2, uniq % 2 == 1, wts, hard
    )


def _unique_rows(rows: IntArray, base: int) -> tuple[IntArray, IntArray]:
    """``np.unique(rows, axis=0)`` via a mixed-radix key per row (if it fits)."""
    if rows.shape[1] * np.log2(base) >= 62:
        uniq, inverse = np.unique(rows, axis=0, return_inverse=True)
        return uniq, inverse.ravel()
    key = np.zeros(len(rows), dtype=np.int64)
    for j in range(rows.shape[1]):
        key = key * base + rows[:, j]
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    return rows[first], inverse.ravel()


def _canonical(codes: IntArray, base: int) -> IntArray:
    """Sort literals inside clauses and clauses inside patterns (equal patterns, equal codes)."""
    codes = np.sort(codes, axis=-1)
    width = codes.shape[-1]
    if width == 1:
        return np.sort(codes, axis=-2)
    if width * np.log2(base) < 62:
        key = np.zeros(codes.shape[:-1], dtype=np.int64)
        for j in range(width):
            key = key * base + codes[..., j]
        order = np.argsort(key, axis=-1, kind="stable")
        return np.take_along_axis(codes, order[..., None], axis=-2)
    return codes
