"""Markov-chain kernels over the blocks of a reduced network (kept apart from the driver, numpyro
style).

Each kernel has ``init(rng, chains) -> state``, ``step(state, rng) -> (state, atom_probs)`` and
``steps(state, rng, n, watch) -> (state, values, atom_probs)`` (``n`` steps; the watched atoms'
values and conditionals after each).  ``state`` is the ``[chains, h + 3]`` boolean array of local
worlds (columns ``h`` FALSE, ``h + 1`` TRUE, ``h + 2`` scratch), so many chains advance together
as array operations; ``atom_probs`` ``[chains, h]`` are the atoms' conditional probabilities of
being true at their last update.  Every random draw comes from the ``numpy.random.Generator``
passed in.  On networks of at most :data:`STATE_BITS` hidden atoms ``steps`` runs on one integer
per chain (its local world's code) with every colour's conditionals tabulated per code.

Both kernels update *sampling blocks* one colour at a time: a block is a binary atom, a functional
block (its one-hot states), or a group of those joined because a hard or near-deterministic formula
ties them (its joint states, those breaking a hard formula inside the group removed).  Blocks of one
colour of a greedy colouring share no formula, so their conditionals are computed and drawn
together: for every (formula, block) pair the formula's truth is evaluated under each state of the
block, and the per-state sums give the block's conditional.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import MLNInferenceError
from ..ground import BlockTable
from .network import ReducedNetwork

__all__ = ["GibbsKernel", "MCSATKernel", "SamplingBlocks", "sampling_blocks"]

BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]
CodeArray = NDArray[np.int32]
"""Local worlds as codes (bit ``i``: hidden atom ``i``)."""

NEAR_DETERMINISTIC = 4.0
"""Formulas with ``|weight|`` at least this (or hard) join the blocks they touch."""
MERGE_LIMIT = 64
"""Most joint states (before removing those breaking hard formulas) of a joined block."""
TABLE_BITS = 12
"""Blocks with Markov blankets of at most this many atoms get a Gibbs lookup table ..."""
TABLE_LIMIT = 2**20
"""... while a colour's tables have at most this many entries."""
INIT_SWEEPS = 200
"""Most annealed sweeps spent finding initial worlds that satisfy the hard formulas."""
STATE_BITS = 16
"""Networks of at most this many hidden atoms run Gibbs on each chain's local world as one integer
(bit ``i``: hidden atom ``i``), with each colour's conditionals looked up by that integer ..."""
STATE_LIMIT = 2**21
"""... while those tables have at most this many entries in all (MC-SAT: its truth tables of
formulas and (formula, block) pairs at most ``8 * STATE_LIMIT``)."""


@dataclass(frozen=True)
class SamplingBlocks:
    """The blocks a kernel updates: a :class:`BlockTable` over the network's local atoms."""

    table: BlockTable
    joined: int  # how many blocks of the network were joined into larger ones


def _find(parent: list[int], b: int) -> int:
    while parent[b] != b:
        parent[b] = parent[parent[b]]
        b = parent[b]
    return b


def _pattern_blocks(net: ReducedNetwork, of_atom: IntArray, u: int) -> list[int]:
    h = net.n_hidden
    return sorted({int(b) for b in of_atom[np.minimum(net.atoms[u], h + 1)].ravel() if b >= 0})


def sampling_blocks(net: ReducedNetwork, world: int = 0) -> SamplingBlocks:
    """Join the network's blocks along hard / near-deterministic formulas (up to
    :data:`MERGE_LIMIT` joint states each) and enumerate the joint states."""
    base = net.blocks
    h = net.n_hidden
    weights, hard = net.weights[world], net.hard[world]
    strong = np.flatnonzero(hard | (np.abs(weights) >= NEAR_DETERMINISTIC))
    parent = list(range(base.size))
    size = [int(k) for k in base.nstates]
    for u in strong:
        touched = _pattern_blocks(net, base.of_atom, int(u))
        for b in touched[1:]:
            ra, rb = _find(parent, touched[0]), _find(parent, b)
            if ra != rb and size[ra] * size[rb] <= MERGE_LIMIT:
                parent[rb] = ra
                size[ra] *= size[rb]
    groups: dict[int, list[int]] = {}
    for b in range(base.size):
        groups.setdefault(_find(parent, b), []).append(b)
    if len(groups) == base.size:
        return SamplingBlocks(base, 0)
    hard_pats = [
        (int(u), set(_pattern_blocks(net, base.of_atom, int(u)))) for u in np.flatnonzero(hard)
    ]
    atoms_list: list[IntArray] = []
    tables: list[BoolArray] = []
    for members in groups.values():
        atoms = np.concatenate([base.atoms[b][base.atoms[b] >= 0] for b in members])
        parts = [base.states[b, : base.nstates[b], : (base.atoms[b] >= 0).sum()] for b in members]
        grid = np.indices([len(p) for p in parts]).reshape(len(parts), -1)
        table = np.concatenate([p[grid[i]] for i, p in enumerate(parts)], axis=1)
        inside = [u for u, bs in hard_pats if bs and bs <= set(members)]
        if inside:
            world_arr = np.zeros((len(table), h + 2), dtype=bool)
            world_arr[:, h + 1] = True
            world_arr[:, atoms] = table
            ok = net.truth(world_arr)[:, inside].all(-1)
            if not ok.any():
                raise MLNInferenceError("the evidence contradicts the hard formulas")
            table = table[ok]
        atoms_list.append(atoms)
        tables.append(table)
    nb = len(tables)
    width = max(len(a) for a in atoms_list)
    kmax = max(2, max(len(t) for t in tables))
    atoms_arr = np.full((nb, width), -1, dtype=np.int64)
    states = np.zeros((nb, kmax, width), dtype=bool)
    nstates = np.zeros(nb, dtype=np.int64)
    of_atom = np.full(h + 2, -1, dtype=np.int64)
    pos = np.zeros(h + 2, dtype=np.int64)
    for b, (atoms, table) in enumerate(zip(atoms_list, tables, strict=True)):
        atoms_arr[b, : len(atoms)] = atoms
        states[b, : len(table), : len(atoms)] = table
        nstates[b] = len(table)
        of_atom[atoms] = b
        pos[atoms] = np.arange(len(atoms))
    table_ = BlockTable(atoms_arr, states, nstates, of_atom, pos)
    return SamplingBlocks(table_, base.size - nb)


def local_worlds(h: int, chunk: int = 4096) -> list[BoolArray]:
    """Every local world of ``h`` hidden atoms, in chunks ``[n, h + 3]``, in the order of their
    codes (bit ``i``: hidden atom ``i``)."""
    out = []
    for start in range(0, 2**h, chunk):
        codes = np.arange(start, min(start + chunk, 2**h))
        world = np.zeros((len(codes), h + 3), dtype=bool)
        world[:, :h] = (codes[:, None] >> np.arange(h)) & 1 == 1
        world[:, h + 1] = True
        out.append(world)
    return out


def formula_truth_table(net: ReducedNetwork) -> BoolArray | None:
    """Truth ``[2**h, U]`` of every formula of ``net`` in every local world (by code), each read
    from a table over the few hidden atoms it reads (``None`` past :data:`STATE_BITS` atoms or
    :data:`TABLE_BITS` atoms read by one formula)."""
    h = net.n_hidden
    reads = [np.unique(a[a < h]) for a in net.atoms]
    if h > STATE_BITS or max((len(r) for r in reads), default=0) > TABLE_BITS:
        return None
    codes = np.arange(2**h)
    out = np.empty((len(reads), 2**h), dtype=bool)
    for u, atoms in enumerate(reads):
        small = np.zeros((2 ** len(atoms), h + 2), dtype=bool)
        small[:, atoms] = (np.arange(len(small))[:, None] >> np.arange(len(atoms))) & 1 == 1
        small[:, h + 1] = True
        table = (small[:, net.atoms[u]] == net.signs[u]).any(-1).all(-1)
        index = np.zeros(2**h, dtype=np.int64)
        for j, a in enumerate(atoms):
            index |= ((codes >> a) & 1) << j
        out[u] = table[index]
    return np.ascontiguousarray(out.T)


@dataclass(frozen=True)
class _Table:
    """A colour's Gibbs conditionals indexed by the blocks' Markov-blanket states."""

    blanket: IntArray  # [M, B] blanket atoms of each block (pad: scratch column, always false)
    powers: IntArray  # [B] 2**j
    cdf: FloatArray  # [M, 2**B, K] cumulative conditional of the block's states
    cond: FloatArray  # [M, 2**B, A] conditional probability of each of the block's atoms


@dataclass(frozen=True)
class _StateTable:
    """A colour's Gibbs conditionals indexed by the code of the whole local world (bit ``i``:
    hidden atom ``i``)."""

    cdf: FloatArray  # [2**h, M * (K - 1)] cumulative conditional of block m's states 0..K-2
    cond: FloatArray  # [2**h * M * A] conditional probability of each block atom, row-major
    steps: IntArray  # [M * (K - 1)] code of block m's state k + 1 minus that of state k
    first: int  # the code of every block in its state 0
    keep: int  # the bits of the atoms outside the colour's blocks
    blocks: int  # M
    states: int  # K
    columns: dict[int, int]  # local atom -> its column in a row of ``cond``


def _gibbs_draws(
    rng: np.random.Generator, shape: tuple[int, ...], table: _StateTable
) -> FloatArray:
    """Uniform numbers ``[*shape, M * (K - 1)]`` for :func:`_draw_codes`."""
    u = rng.random((*shape, table.blocks))
    return u if table.states == 2 else np.repeat(u, table.states - 1, axis=-1)


def _draw_codes(table: _StateTable, code: CodeArray, u: FloatArray) -> CodeArray:
    """One draw of the colour's blocks for local worlds ``code``: ``u[chains, M * (K - 1)]``
    holds each block's uniform number K - 1 times.  Block m lands in the first state whose
    cumulative probability passes its ``u``, i.e. past every state whose does not; those are
    counted, as code steps, by one product."""
    below = table.cdf.take(code, axis=0) <= u
    return (code & table.keep) + table.first + below @ table.steps


@dataclass(frozen=True)
class _SliceTable:
    """A colour's uniform slice draws indexed by the blocks' blanket states and the kept
    constraints of their pairs (two bits a pair: kept true, kept false)."""

    blanket: IntArray  # [M, B] blanket atoms of each block (pad: scratch column, always false)
    pairs: IntArray  # [M, Q] the pairs' formulas (pad: -1, a column never kept)
    powers: IntArray  # [B] 2**j
    pair_powers: IntArray  # [Q] 4**j * 2**B
    cdf: FloatArray  # [M, 2**(B + 2Q), K] cumulative uniform distribution over allowed states
    stuck: BoolArray  # [M, 2**(B + 2Q)] no state allowed (never met from a world in the slice)


@dataclass(frozen=True)
class _Colour:
    """Blocks updated together and their (formula, block) pairs."""

    atoms: IntArray  # [M, A] local atoms of the blocks (pad: scratch column)
    states: BoolArray  # [M, K, A]
    state_values: FloatArray  # the same as 0.0 / 1.0
    invalid: BoolArray  # [M, K] padding states
    pattern: IntArray  # [P] the pair's formula
    lits: IntArray  # [P, C, L]
    signs: BoolArray  # [P, C, L]
    outside: BoolArray  # [P, C, L] literal not in the pair's block
    bits: NDArray[np.unsignedinteger]  # [C] bit of each clause
    inside_bits: NDArray[
        np.unsignedinteger
    ]  # [P, K] clauses the block's literals satisfy in state k (bit set)
    full: NDArray[np.unsignedinteger]  # [P, 1] all clause bits
    padded: bool  # some block has fewer states than K
    incidence: FloatArray  # [M, P] pair → block


def _slice_codes(
    col: _Colour,
    table: _StateTable,
    pair_truth: BoolArray,
    code: CodeArray,
    need_true: BoolArray,
    kept: BoolArray,
    u: FloatArray,
) -> CodeArray:
    """:meth:`_Sweeper.slice_sweep` for one colour on local worlds ``code``: each block drawn
    uniformly among its states under which every ``kept`` formula (``[chains, U]``) has the truth
    ``need_true`` (true for a kept ``need_true``, false for a kept ``need_false`` constraint), read
    from its pairs' truth table (:meth:`_Sweeper.pair_truth_tables`).  The current state is among
    them, so there always is one."""
    chains, k = len(code), col.states.shape[1]
    truth = pair_truth.take(code, axis=0).reshape(chains, -1, k)
    broken = (truth != need_true[:, col.pattern, None]) & kept[:, col.pattern, None]
    allowed = (col.incidence @ broken) == 0  # [chains, M, K]
    if col.padded:
        allowed &= ~col.invalid
    cum = np.cumsum(allowed, axis=-1)
    below = cum[..., :-1] <= u * cum[..., -1:]
    return (code & table.keep) + table.first + below.reshape(chains, -1) @ table.steps


class _Sweeper:
    """One sweep over all colours, with the per-formula terms given by the caller."""

    def __init__(self, net: ReducedNetwork, used: IntArray, blocks: BlockTable) -> None:
        h = net.n_hidden
        self.h = h
        pat_blocks = [_pattern_blocks(net, blocks.of_atom, int(u)) for u in used]
        adj: list[set[int]] = [set() for _ in range(blocks.size)]
        for bs in pat_blocks:
            for b in bs:
                adj[b].update(x for x in bs if x != b)
        colour = np.full(blocks.size, -1)
        for b in sorted(range(blocks.size), key=lambda x: (-len(adj[x]), x)):
            taken = {int(colour[x]) for x in adj[b]}
            colour[b] = next(c for c in range(blocks.size + 1) if c not in taken)
        n_clauses = net.atoms.shape[1]
        if n_clauses > 62:
            raise MLNInferenceError(
                f"a formula has {n_clauses} clauses in CNF; the samplers take at most 62"
            )
        dtype = next(
            t for t in (np.uint8, np.uint16, np.uint32, np.uint64) if np.iinfo(t).bits >= n_clauses
        )
        bits = np.left_shift(1, np.arange(n_clauses)).astype(dtype)
        self.colours: list[_Colour] = []
        for c in range(int(colour.max()) + 1 if blocks.size else 0):
            members = np.flatnonzero(colour == c)
            k = int(blocks.nstates[members].max())  # states of this colour's largest block
            where = {int(b): i for i, b in enumerate(members)}
            pick = [(j, where[b]) for j, bs in enumerate(pat_blocks) for b in bs if b in where]
            p_idx = used[[j for j, _ in pick]] if pick else np.zeros(0, dtype=np.int64)
            p_blk = np.array([i for _, i in pick], dtype=np.int64)
            lits = net.atoms[p_idx]
            owner = members[p_blk]
            inside = blocks.of_atom[lits] == owner[:, None, None]
            pos = blocks.pos_of_atom[lits]
            values = blocks.states[
                owner[:, None, None, None], np.arange(k)[None, :, None, None], pos[:, None]
            ]
            incidence = np.zeros((len(members), len(p_idx)))
            incidence[p_blk, np.arange(len(p_idx))] = 1.0
            self.colours.append(
                _Colour(
                    atoms=np.where(blocks.atoms[members] < 0, h + 2, blocks.atoms[members]),
                    states=blocks.states[members, :k],
                    state_values=blocks.states[members, :k].astype(float),
                    invalid=np.arange(k)[None, :] >= blocks.nstates[members][:, None],
                    pattern=p_idx,
                    lits=lits,
                    signs=net.signs[p_idx],
                    outside=~inside,
                    bits=bits,
                    inside_bits=(inside[:, None] & (values == net.signs[p_idx][:, None])).any(-1)
                    @ bits,
                    full=np.full((len(p_idx), 1), bits.sum(), dtype=dtype),
                    padded=bool((np.arange(k)[None, :] >= blocks.nstates[members][:, None]).any()),
                    incidence=incidence,
                )
            )

    def energy(
        self,
        col: _Colour,
        world: BoolArray,
        weights: FloatArray | None,
        need_true: BoolArray,
        need_false: BoolArray | None,
        penalty: float,
    ) -> FloatArray:
        """Log-potential ``[chains, M, K]`` of every state of the colour's blocks given the rest
        of ``world`` (see :meth:`sweep`)."""
        chains = world.shape[0]
        outside_bits = ((world[:, col.lits] == col.signs) & col.outside).any(-1) @ col.bits
        # truth [P, chains, K] of each pair's formula under each state of its block
        truth = (outside_bits.T[:, :, None] | col.inside_bits[:, None, :]) == col.full[:, :, None]
        n_pairs, n_members = len(col.pattern), len(col.atoms)
        flat = truth.reshape(n_pairs, -1)
        if weights is None:
            energy = np.zeros((n_members, chains, truth.shape[2]))
        else:
            energy = ((col.incidence * weights[col.pattern]) @ flat).reshape(n_members, chains, -1)
        nt = need_true[..., col.pattern].T.reshape(n_pairs, -1, 1)
        if nt.any() or need_false is not None:
            broken = ~truth & nt
            if need_false is not None:
                broken |= truth & need_false[..., col.pattern].T.reshape(n_pairs, -1, 1)
            n_broken = (col.incidence @ broken.reshape(n_pairs, -1)).reshape(energy.shape)
            if math.isinf(penalty):
                energy = np.where(n_broken > 0, -np.inf, energy)
            else:
                energy = energy - penalty * n_broken
        out = energy.transpose(1, 0, 2)  # [chains, M, K]
        if col.padded:
            out = np.where(col.invalid[None], -np.inf, out)
        return out

    def tables(self, weights: FloatArray, hard: BoolArray) -> list[_Table | None]:
        """Per colour, the blocks' conditionals for every state of their Markov blankets (when
        the blankets have at most :data:`TABLE_BITS` atoms and the tables
        :data:`TABLE_LIMIT` entries), so that a Gibbs sweep is lookups."""
        out: list[_Table | None] = []
        h = self.h
        for col in self.colours:
            blankets = self.blankets(col)
            bits = max((len(b) for b in blankets), default=0)
            n_cfg = 2**bits
            k = col.states.shape[1]
            if bits > TABLE_BITS or len(col.atoms) * n_cfg * k > TABLE_LIMIT:
                out.append(None)
                continue
            blanket = np.full((len(col.atoms), max(bits, 1)), h + 2, dtype=np.int64)
            config = (np.arange(n_cfg)[:, None] >> np.arange(max(bits, 1))[None, :]) & 1 == 1
            cdf = np.zeros((len(col.atoms), n_cfg, k))
            cond = np.zeros((len(col.atoms), n_cfg, col.states.shape[2]))
            for m, atoms in enumerate(blankets):
                blanket[m, : len(atoms)] = atoms
                world = np.zeros((n_cfg, h + 3), dtype=bool)
                world[:, h + 1] = True
                world[:, blanket[m]] = config
                world[:, h + 2] = False
                energy = self.energy(col, world, weights, hard, None, math.inf)[:, m]
                top = energy.max(-1, keepdims=True)
                prob = np.exp(energy - np.where(np.isneginf(top), 0.0, top))
                total = prob.sum(-1, keepdims=True)
                # blanket states no world satisfying the hard formulas has: never looked up
                prob = np.where(total > 0, prob / np.where(total > 0, total, 1.0), 1.0 / k)
                cdf[m] = np.cumsum(prob, axis=-1)
                cond[m] = prob @ col.state_values[m]
            powers = np.left_shift(1, np.arange(blanket.shape[1]))
            out.append(_Table(blanket, powers, cdf, cond))
        return out

    def state_tables(
        self, weights: FloatArray, hard: BoolArray, tables: list[_Table | None]
    ) -> list[_StateTable] | None:
        """Per colour, the blocks' conditionals for every local world (when the network has at
        most :data:`STATE_BITS` hidden atoms and the tables :data:`STATE_LIMIT` entries), so
        that a sweep is a lookup and a draw per colour on one integer per chain.  They are read
        from the colour's blanket table (:meth:`tables`, the same weights) where it has one."""
        h = self.h
        size = sum(col.states.shape[0] * col.states.shape[1] for col in self.colours)
        if h > STATE_BITS or 2**h * size > STATE_LIMIT:
            return None
        world = np.concatenate(local_worlds(h))
        bit = np.append(np.left_shift(1, np.arange(h)), [0, 0, 0])  # FALSE, TRUE, scratch: none
        out = []
        for col, blanket_table in zip(self.colours, tables, strict=True):
            k = col.states.shape[1]
            if blanket_table is not None:
                rows = np.arange(len(col.atoms))[None]
                idx = world[:, blanket_table.blanket] @ blanket_table.powers  # [2**h, M]
                cum = blanket_table.cdf[rows, idx]
                cond = blanket_table.cond[rows, idx]
            else:
                energy = self.energy(col, world, weights, hard, None, math.inf)  # [2**h, M, K]
                top = energy.max(-1, keepdims=True)
                prob = np.exp(energy - np.where(np.isneginf(top), 0.0, top))
                total = prob.sum(-1, keepdims=True)
                # worlds breaking a hard formula: never met by a chain
                prob = np.where(total > 0, prob / np.where(total > 0, total, 1.0), 1.0 / k)
                cum = np.cumsum(prob, axis=-1)
                cond = np.einsum("smk,mka->sma", prob, col.state_values)
            n_valid = (~col.invalid).sum(-1)
            last = np.arange(k)[None, :] >= n_valid[:, None] - 1  # never passed: the last state
            cdf = np.where(last[None], 2.0, cum)[..., :-1]
            block_codes = (col.states * bit[col.atoms][:, None, :]).sum(-1)  # [M, K]
            keep = (2**h - 1) & ~int(bit[col.atoms].sum())
            m = col.atoms.shape[0]
            columns = {int(x): j for j, x in enumerate(col.atoms.ravel()) if x < h}
            out.append(
                _StateTable(
                    np.ascontiguousarray(cdf.reshape(2**h, -1)),
                    np.ascontiguousarray(cond).ravel(),
                    np.diff(block_codes, axis=-1).ravel().astype(np.int32),
                    int(block_codes[:, 0].sum()),
                    keep,
                    m,
                    k,
                    columns,
                )
            )
        return out

    def pair_truth_tables(self, formula_truth: BoolArray) -> list[BoolArray] | None:
        """Per colour, the truth ``[2**h, P * K]`` of each (formula, block) pair's formula with
        the block in each of its states, for every local world (see :meth:`state_tables`), read
        from the formulas' truth table ``formula_truth[2**h, U]``."""
        h = self.h
        size = sum(len(col.pattern) * col.states.shape[1] for col in self.colours)
        if 2**h * size > 8 * STATE_LIMIT:
            return None
        bit = np.append(np.left_shift(1, np.arange(h)), [0, 0, 0])
        by_formula = np.ascontiguousarray(formula_truth.T)
        codes = np.arange(2**h)
        out = []
        for col in self.colours:
            block_codes = (col.states * bit[col.atoms][:, None, :]).sum(-1)  # [M, K]
            owner = col.incidence.argmax(0)  # the block of each pair
            others = (2**h - 1) & ~bit[col.atoms].sum(-1)[owner]  # [P]
            k = col.states.shape[1]
            truth = np.empty((len(col.pattern) * k, 2**h), dtype=bool)
            for p, u in enumerate(col.pattern):
                kept = codes & others[p]
                for j in range(k):
                    truth[p * k + j] = by_formula[u][kept | block_codes[owner[p], j]]
            truth = np.ascontiguousarray(truth.T)
            out.append(truth)
        return out

    def blankets(self, col: _Colour) -> list[list[int]]:
        """The hidden atoms outside each block of ``col`` that its pairs' formulas read."""
        out = []
        for m in range(len(col.atoms)):
            pairs = col.incidence[m] > 0
            lits = col.lits[pairs][col.outside[pairs]]
            out.append(sorted({int(a) for a in lits.ravel() if a < self.h}))
        return out

    def slice_tables(self) -> list[_SliceTable | None]:
        """Per colour, the allowed states of its blocks for every blanket state and every choice
        of kept constraints (when that takes at most :data:`TABLE_BITS` bits and the tables
        :data:`TABLE_LIMIT` entries), so that a slice sweep is lookups."""
        out: list[_SliceTable | None] = []
        h = self.h
        for col in self.colours:
            blankets = self.blankets(col)
            pairs = [np.flatnonzero(col.incidence[m] > 0) for m in range(len(col.atoms))]
            n_b = max((len(b) for b in blankets), default=0)
            n_q = max((len(q) for q in pairs), default=0)
            bits = n_b + 2 * n_q
            k = col.states.shape[1]
            if bits > TABLE_BITS or len(col.atoms) * 2**bits * k > TABLE_LIMIT:
                out.append(None)
                continue
            blanket = np.full((len(col.atoms), max(n_b, 1)), h + 2, dtype=np.int64)
            pair_formula = np.full((len(col.atoms), max(n_q, 1)), -1, dtype=np.int64)
            config = (np.arange(2**n_b)[:, None] >> np.arange(max(n_b, 1))[None, :]) & 1 == 1
            index = np.arange(2**bits)
            codes = (index[:, None] >> (n_b + 2 * np.arange(max(n_q, 1)))[None, :]) & 3
            cdf = np.zeros((len(col.atoms), 2**bits, k))
            stuck = np.zeros((len(col.atoms), 2**bits), dtype=bool)
            for m, atoms in enumerate(blankets):
                blanket[m, : len(atoms)] = atoms
                pair_formula[m, : len(pairs[m])] = col.pattern[pairs[m]]
                world = np.zeros((2**n_b, h + 3), dtype=bool)
                world[:, h + 1] = True
                world[:, blanket[m]] = config
                world[:, h + 2] = False
                q = pairs[m]
                lits = world[:, col.lits[q]] == col.signs[q]
                outside_bits = (lits & col.outside[q]).any(-1) @ col.bits
                truth = (outside_bits[:, :, None] | col.inside_bits[q][None]) == col.full[q][None]
                # [2**bits, Q, K]: truth of each of the block's pairs under each state
                rows = truth[index % 2**n_b]
                code = codes[:, : len(pairs[m]), None]
                broken = ((code == 1) & ~rows) | ((code == 2) & rows)
                allowed = ~broken.any(1) & ~col.invalid[m][None]
                cum = np.cumsum(allowed, axis=-1, dtype=float)
                total = cum[:, -1:]
                stuck[m] = total[:, 0] == 0
                cdf[m] = cum / np.where(total > 0, total, 1.0)
            powers = np.left_shift(1, np.arange(blanket.shape[1]))
            pair_powers = np.left_shift(1, n_b + 2 * np.arange(pair_formula.shape[1]))
            out.append(_SliceTable(blanket, pair_formula, powers, pair_powers, cdf, stuck))
        return out

    def sweep(
        self,
        world: BoolArray,
        rng: np.random.Generator,
        weights: FloatArray | None,
        need_true: BoolArray,
        need_false: BoolArray | None,
        penalty: float = math.inf,
        tables: list[_Table | None] | None = None,
    ) -> tuple[BoolArray, FloatArray]:
        """Draw every block from its conditional given the rest, in place in ``world``; also
        return each atom's conditional probability of being true ``[chains, h]`` at its update
        (a Rao-Blackwellised estimate of its marginal).

        The log-potential of a block state sums ``weights[u]`` of the formulas it makes true,
        minus ``penalty`` for each formula with ``need_true`` (``[U]`` or ``[chains, U]``) it
        makes false and each with ``need_false`` it makes true.  ``tables`` (from
        :meth:`tables` with the same weights and hard formulas) replace that computation by
        lookups where a colour has one.
        """
        chains = world.shape[0]
        atom_probs = np.zeros((chains, self.h + 3))
        for c, col in enumerate(self.colours):
            table = tables[c] if tables is not None else None
            rows = np.arange(len(col.atoms))[None]
            u = rng.random((chains, len(col.atoms), 1))
            if table is not None:
                idx = world[:, table.blanket] @ table.powers  # [chains, M]
                cum = table.cdf[rows, idx]
                draw = np.minimum((cum <= u).sum(-1), col.states.shape[1] - 1)
                world[:, col.atoms] = col.states[rows, draw]
                world[:, self.h + 2] = False
                atom_probs[:, col.atoms] = table.cond[rows, idx]
                continue
            energy = self.energy(col, world, weights, need_true, need_false, penalty)
            top = energy.max(-1, keepdims=True)
            stuck = np.isneginf(top[..., 0])
            prob = np.exp(energy - np.where(stuck[..., None], 0.0, top))
            cum = np.cumsum(prob, axis=-1)
            draw = np.minimum((cum <= u * cum[..., -1:]).sum(-1), col.states.shape[1] - 1)
            new = col.states[rows, draw]
            current = world[:, col.atoms]
            world[:, col.atoms] = np.where(stuck[..., None], current, new)
            world[:, self.h + 2] = False
            cond = ((prob / cum[..., -1:])[:, :, None, :] @ col.state_values)[:, :, 0]
            atom_probs[:, col.atoms] = np.where(stuck[..., None], current, cond)
        return world, atom_probs[:, : self.h]

    def slice_sweep(
        self,
        world: BoolArray,
        rng: np.random.Generator,
        need_true: BoolArray,
        need_false: BoolArray,
        tables: list[_SliceTable | None] | None = None,
    ) -> BoolArray:
        """Draw every block uniformly among its states that keep every constraint
        (``need_true`` and ``need_false``, ``[chains, U]``, as in :meth:`sweep`), in place in
        ``world``: the same draws as :meth:`sweep` with no weights and an infinite penalty, without
        the conditional probabilities.  ``tables`` (from :meth:`slice_tables`) replace that
        computation by lookups where a colour has one."""
        chains = world.shape[0]
        code: IntArray | None = None
        for c, col in enumerate(self.colours):
            rows = np.arange(len(col.atoms))[None]
            u = rng.random((chains, len(col.atoms), 1))
            table = tables[c] if tables is not None else None
            if table is not None:
                if code is None:
                    # 1: kept true, 2: kept false; the last column (pad) is never kept
                    code = np.zeros((chains, need_true.shape[1] + 1), dtype=np.int64)
                    code[:, :-1] = need_true + 2 * need_false
                idx = (
                    world[:, table.blanket] @ table.powers
                    + code[:, table.pairs] @ table.pair_powers
                )
                cum = table.cdf[rows, idx]
                draw = np.minimum((cum <= u).sum(-1), col.states.shape[1] - 1)
                new = col.states[rows, draw]
                world[:, col.atoms] = np.where(
                    table.stuck[rows, idx][..., None], world[:, col.atoms], new
                )
                world[:, self.h + 2] = False
                continue
            outside_bits = ((world[:, col.lits] == col.signs) & col.outside).any(-1) @ col.bits
            truth = (outside_bits[:, :, None] | col.inside_bits[None]) == col.full[None]
            wanted = need_true[:, col.pattern]
            kept = wanted | need_false[:, col.pattern]
            broken = (truth != wanted[:, :, None]) & kept[:, :, None]  # [chains, P, K]
            n_broken = col.incidence @ broken  # [chains, M, K]
            allowed = n_broken == 0
            if col.padded:
                allowed &= ~col.invalid[None]
            cum = np.cumsum(allowed, axis=-1)
            total = cum[..., -1:]
            draw = np.minimum((cum <= u * total).sum(-1), col.states.shape[1] - 1)
            new = col.states[rows, draw]
            world[:, col.atoms] = np.where(total == 0, world[:, col.atoms], new)
            world[:, self.h + 2] = False
        return world


class _BlockKernel:
    """Shared plumbing: random initial worlds satisfying the hard formulas."""

    def __init__(self, net: ReducedNetwork, world: int) -> None:
        self.net = net
        self.h = net.n_hidden
        self.weights = net.weights[world]
        self.hard = net.hard[world]
        self.used = np.flatnonzero((self.weights != 0) | self.hard)
        self.blocks = sampling_blocks(net, world)
        self.sweeper = _Sweeper(net, self.used, self.blocks.table)
        self._watched: tuple[bytes, list[tuple[IntArray, FloatArray]]] | None = None

    def steps(
        self, state: BoolArray, rng: np.random.Generator, n: int, watch: IntArray
    ) -> tuple[BoolArray, BoolArray, FloatArray]:
        """``n`` steps from ``state``; also the values ``[n, chains, len(watch)]`` of the local
        atoms ``watch`` after each step and their ``atom_probs`` (``0`` off the hidden atoms)."""
        chains = state.shape[0]
        values = np.zeros((n, chains, len(watch)), dtype=bool)
        probs = np.zeros((n, chains, len(watch)))
        hidden = watch < self.h
        for t in range(n):
            state, atom_probs = self.step(state, rng)
            values[t] = state[:, watch]
            probs[t][:, hidden] = atom_probs[:, watch[hidden]]
        return state, values, probs

    def step(self, state: BoolArray, rng: np.random.Generator) -> tuple[BoolArray, FloatArray]:
        raise NotImplementedError

    def encode(self, state: BoolArray) -> CodeArray:
        """Local worlds ``[chains, h + 3]`` as codes (bit ``i``: hidden atom ``i``)."""
        bits = np.left_shift(1, np.arange(self.h), dtype=np.int32)
        return np.asarray(state[:, : self.h].astype(np.int32) @ bits)

    def state_outputs(
        self,
        tables: list[_StateTable],
        before: CodeArray,
        after: CodeArray,
        watch: IntArray,
    ) -> tuple[BoolArray, BoolArray, FloatArray]:
        """:meth:`steps`' outputs from the codes ``before[c, t]`` each colour's last Gibbs update
        in step ``t`` started from and ``after[t]`` each step ended in."""
        h = self.h
        bit = np.left_shift(1, np.arange(h + 3), dtype=np.int32)
        code = after[-1]
        out = np.zeros((len(code), h + 3), dtype=bool)
        out[:, :h] = (code[:, None] & bit[:h]) != 0
        out[:, h + 1] = True
        # the TRUE column as a bit that is always set
        values = ((after | bit[h + 1])[..., None] & bit[watch]) != 0
        probs = np.zeros((*after.shape, len(watch)))
        for c, (mine, cond) in enumerate(self.watched_conditionals(tables, watch)):
            if len(mine):
                probs[..., mine] = cond.take(before[c], axis=0)
        return out, values, probs

    def watched_conditionals(
        self, tables: list[_StateTable], watch: IntArray
    ) -> list[tuple[IntArray, FloatArray]]:
        """Per colour, the places in ``watch`` of its atoms and their conditionals
        ``[2**h, len]`` (kept for the last ``watch`` asked)."""
        key = watch.tobytes()
        if self._watched is None or self._watched[0] != key:
            h = self.h
            parts = []
            for table in tables:
                mine = np.array([j for j, a in enumerate(watch) if int(a) in table.columns])
                cols = [table.columns[int(watch[j])] for j in mine]
                cond = table.cond.reshape(2**h, -1)[:, cols]
                parts.append((mine.astype(np.int64), np.ascontiguousarray(cond)))
            self._watched = (key, parts)
        return self._watched[1]

    def random_worlds(self, rng: np.random.Generator, chains: int) -> BoolArray:
        table = self.blocks.table
        world = np.zeros((chains, self.h + 3), dtype=bool)
        world[:, self.h + 1] = True
        if table.size:
            draw = (rng.random((chains, table.size)) * table.nstates[None]).astype(np.int64)
            vals = table.states[np.arange(table.size)[None], draw]
            world[:, np.where(table.atoms < 0, self.h + 2, table.atoms)] = vals
            world[:, self.h + 2] = False
        return world

    def pattern_truth(self, world: BoolArray) -> BoolArray:
        """Truth ``[chains, U]`` of every formula of the network."""
        return self.net.truth(world[:, : self.h + 2])

    def init(self, rng: np.random.Generator, chains: int) -> BoolArray:
        """Random worlds, then annealed sweeps on the number of broken hard formulas until every
        chain satisfies them."""
        world = self.random_worlds(rng, chains)
        if not self.hard.any():
            return world
        hard = self.hard[None]
        done = np.asarray(self.pattern_truth(world)[:, self.hard].all(-1), dtype=bool)
        for i in range(INIT_SWEEPS):
            if done.all():
                return world
            trial, _ = self.sweeper.sweep(
                world.copy(), rng, None, hard, None, penalty=1.0 + 4.0 * i / INIT_SWEEPS
            )
            world = np.where(done[:, None], world, trial)
            done |= np.asarray(self.pattern_truth(world)[:, self.hard].all(-1), dtype=bool)
        if done.all():
            return world
        raise MLNInferenceError("no state satisfying the hard formulas and the evidence was found")


class GibbsKernel(_BlockKernel):
    """Block Gibbs sampling: each sampling block is drawn from its conditional given its Markov
    blanket, one colour of blocks at a time, for all chains at once."""

    def __init__(self, net: ReducedNetwork, world: int = 0) -> None:
        super().__init__(net, world)
        self.soft = np.where(self.hard, 0.0, self.weights)
        self.tables = self.sweeper.tables(self.soft, self.hard)
        self.state_tables = self.sweeper.state_tables(self.soft, self.hard, self.tables)

    def step(self, state: BoolArray, rng: np.random.Generator) -> tuple[BoolArray, FloatArray]:
        if self.state_tables is not None:
            watch = np.arange(self.h)
            state, _, probs = self.steps(state, rng, 1, watch)
            return state, probs[0]
        return self.sweeper.sweep(state.copy(), rng, self.soft, self.hard, None, tables=self.tables)

    def steps(
        self, state: BoolArray, rng: np.random.Generator, n: int, watch: IntArray
    ) -> tuple[BoolArray, BoolArray, FloatArray]:
        tables = self.state_tables
        if tables is None:
            return super().steps(state, rng, n, watch)
        chains, n_c = state.shape[0], len(tables)
        code = self.encode(state)
        draws = [_gibbs_draws(rng, (n, chains), t) for t in tables]
        before = np.empty((n_c, n, chains), dtype=np.int32)
        after = np.empty((n, chains), dtype=np.int32)
        for t in range(n):
            for c, table in enumerate(tables):
                before[c, t] = code
                code = _draw_codes(table, code, draws[c][t])
            after[t] = code
        return self.state_outputs(tables, before, after, watch)


class MCSATKernel(_BlockKernel):
    """MC-SAT (Poon & Domingos 2006): slice sampling over the formulas' constraints, interleaved
    with block-Gibbs sweeps.

    Each step keeps every satisfied positive-weight formula, and every falsified negative-weight
    one (as its negation), with probability ``1 − exp(−|w|)``, plus all hard ones; the chain then
    moves within the worlds satisfying the kept constraints by ``sweeps`` block-Gibbs sweeps of the
    uniform distribution over them (each block drawn uniformly among its states that keep every
    kept constraint).  Starting from the current world, which satisfies them, these moves leave
    the uniform distribution over the slice invariant, so the slice step has the MLN's
    distribution as its stationary distribution.  ``gibbs_sweeps`` sweeps of :class:`GibbsKernel`
    follow (they leave the same distribution invariant); they move the blocks a kept constraint
    pins, which the slice moves alone do slowly.  Joined blocks (see :func:`sampling_blocks`) and
    functional blocks move as one.
    """

    def __init__(
        self, net: ReducedNetwork, world: int = 0, sweeps: int = 1, gibbs_sweeps: int = 1
    ) -> None:
        super().__init__(net, world)
        w = np.where(self.hard, 0.0, self.weights)
        self.soft = w
        self.keep_prob = -np.expm1(-np.abs(w))
        self.positive = w > 0
        self.negative = w < 0
        self.sweeps = sweeps
        self.gibbs_sweeps = gibbs_sweeps
        self.tables = self.sweeper.tables(self.soft, self.hard) if gibbs_sweeps else None
        self.slice_tables = self.sweeper.slice_tables() if gibbs_sweeps else None
        self.state_tables = (
            self.sweeper.state_tables(self.soft, self.hard, self.tables)
            if self.tables is not None
            else None
        )
        self.formula_truth = formula_truth_table(net) if self.state_tables else None
        self.pair_tables = (
            None
            if self.formula_truth is None
            else self.sweeper.pair_truth_tables(self.formula_truth)
        )

    def steps(
        self, state: BoolArray, rng: np.random.Generator, n: int, watch: IntArray
    ) -> tuple[BoolArray, BoolArray, FloatArray]:
        tables, pairs, truth_of = self.state_tables, self.pair_tables, self.formula_truth
        if tables is None or pairs is None or truth_of is None:
            return super().steps(state, rng, n, watch)
        chains = state.shape[0]
        colours = self.sweeper.colours
        code = self.encode(state)
        slice_u = [rng.random((n, self.sweeps, chains, len(col.atoms), 1)) for col in colours]
        gibbs_u = [_gibbs_draws(rng, (n, self.gibbs_sweeps, chains), t) for t in tables]
        coins = rng.random((n, chains, len(self.keep_prob))) < self.keep_prob
        before = np.empty((len(tables), n, chains), dtype=np.int32)
        after = np.empty((n, chains), dtype=np.int32)
        for t in range(n):
            # a kept formula keeps its truth: satisfied positive, falsified negative ones, hard
            truth = truth_of.take(code, axis=0)
            kept = (coins[t] & np.where(truth, self.positive, self.negative)) | self.hard
            for r in range(self.sweeps):
                for c, (col, table) in enumerate(zip(colours, tables, strict=True)):
                    code = _slice_codes(col, table, pairs[c], code, truth, kept, slice_u[c][t, r])
            for r in range(self.gibbs_sweeps):
                for c, table in enumerate(tables):
                    before[c, t] = code
                    code = _draw_codes(table, code, gibbs_u[c][t, r])
            after[t] = code
        return self.state_outputs(tables, before, after, watch)

    def step(self, state: BoolArray, rng: np.random.Generator) -> tuple[BoolArray, FloatArray]:
        world = state.copy()
        truth = self.pattern_truth(world)
        coin = rng.random(truth.shape) < self.keep_prob[None]
        need_true = self.hard[None] | (coin & truth & self.positive[None])
        need_false = coin & ~truth & self.negative[None]
        probs = np.zeros((world.shape[0], self.h))
        for _ in range(self.sweeps):
            if self.gibbs_sweeps:
                world = self.sweeper.slice_sweep(
                    world, rng, need_true, need_false, tables=self.slice_tables
                )
            else:
                world, probs = self.sweeper.sweep(world, rng, None, need_true, need_false)
        for _ in range(self.gibbs_sweeps):
            world, probs = self.sweeper.sweep(
                world, rng, self.soft, self.hard, None, tables=self.tables
            )
        return world, probs
