"""Markov-chain kernels over the blocks of a reduced network (kept apart from the driver, numpyro
style).

Each kernel has ``init(rng, chains) -> state``, ``step(state, rng) -> state`` and ``worlds(state)``;
``state`` is the ``[chains, n_blocks]`` array of block states, every random draw comes from the
``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np
from numpy.typing import NDArray

from ..errors import MLNInferenceError
from .network import ReducedNetwork

__all__ = ["GibbsKernel", "MCSATKernel"]

BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]

_MAX_NEGATED_CLAUSES = 1024


class _BlockKernel:
    """Shared plumbing: block states ↔ local worlds (``h`` FALSE, ``h+1`` TRUE, ``h+2`` scratch)."""

    def __init__(self, net: ReducedNetwork, world: int) -> None:
        self.net = net
        self.h = net.n_hidden
        blocks = net.blocks
        self.blocks = blocks
        self.block_atoms = np.where(blocks.atoms < 0, self.h + 2, blocks.atoms)
        self.weights = net.weights[world]
        self.hard = net.hard[world]
        self.used = np.flatnonzero((self.weights != 0) | self.hard)
        self.movable = np.flatnonzero(blocks.nstates > 1)

    def worlds(self, state: IntArray) -> BoolArray:
        chains = state.shape[0]
        out = np.zeros((chains, self.h + 3), dtype=bool)
        out[:, self.h + 1] = True
        nb = self.blocks.size
        if nb:
            vals = self.blocks.states[np.arange(nb)[None, :], state]
            out[np.arange(chains)[:, None, None], self.block_atoms[None]] = vals
        out[:, self.h + 2] = False
        return out

    def random_state(self, rng: np.random.Generator, chains: int) -> IntArray:
        return (rng.random((chains, self.blocks.size)) * self.blocks.nstates[None]).astype(np.int64)

    def _metropolis(
        self,
        state: IntArray,
        clauses: tuple[IntArray, BoolArray],
        active: BoolArray,
        rng: np.random.Generator,
        steps: int,
        temperature: float,
    ) -> tuple[IntArray, IntArray]:
        """Metropolis moves on ``#unsatisfied active clauses`` with symmetric single-block
        proposals."""
        atoms, signs = clauses
        state = state.copy()
        rows = np.arange(state.shape[0])

        def cost(worlds: BoolArray) -> IntArray:
            return ((~(worlds[:, atoms] == signs).any(-1)) & active).sum(-1)

        worlds = self.worlds(state)
        current = cost(worlds)
        if len(self.movable) == 0:
            return state, current
        for _ in range(steps):
            b = self.movable[rng.integers(len(self.movable), size=len(rows))]
            k = self.blocks.nstates[b]
            old = state[rows, b]
            r = (rng.random(len(rows)) * (k - 1)).astype(np.int64)
            new = r + (r >= old)
            proposal = worlds.copy()
            proposal[rows[:, None], self.block_atoms[b]] = self.blocks.states[b, new]
            proposal[:, self.h + 2] = False
            c_new = cost(proposal)
            accept = (c_new <= current) | (
                rng.random(len(rows)) < np.exp(-(c_new - current) / temperature)
            )
            state[rows[accept], b[accept]] = new[accept]
            worlds[accept] = proposal[accept]
            current = np.where(accept, c_new, current)
        return state, current

    def _hard_clauses(self) -> tuple[IntArray, BoolArray]:
        hard = [u for u in self.used if self.hard[u]]
        return _flatten([c for u in hard for c in _clauses(self.net, int(u))], self.h)

    def satisfy_hard(self, state: IntArray, rng: np.random.Generator) -> IntArray:
        clauses = self._hard_clauses()
        if len(clauses[0]) == 0:
            return state
        active = np.ones((state.shape[0], len(clauses[0])), dtype=bool)
        for _ in range(50):
            state, cost = self._metropolis(
                state, clauses, active, rng, 4 * max(1, self.blocks.size), 0.2
            )
            if (cost == 0).all():
                return state
        raise MLNInferenceError("no state satisfying the hard formulas and the evidence was found")


def _clauses(net: ReducedNetwork, u: int) -> list[list[tuple[int, bool]]]:
    """The non-trivial clauses of pattern ``u`` as (local atom, sign) lists."""
    h = net.n_hidden
    out = []
    for atoms, signs in zip(net.atoms[u], net.signs[u], strict=True):
        lits = [(int(a), bool(s)) for a, s in zip(atoms, signs, strict=True) if a < h]
        if any(a == h + 1 and s for a, s in zip(atoms, signs, strict=True)):
            continue
        out.append(lits)
    return out


def _negated(clauses: list[list[tuple[int, bool]]]) -> list[list[tuple[int, bool]]]:
    """CNF of the negation of a CNF (one negated literal chosen from every clause)."""
    size = 1
    for c in clauses:
        size *= len(c)
    if size > _MAX_NEGATED_CLAUSES:
        raise MLNInferenceError(
            "a negatively weighted formula is too large for MC-SAT's clause form"
        )
    return [[(a, not s) for a, s in combo] for combo in product(*clauses)]


def _flatten(clauses: list[list[tuple[int, bool]]], h: int) -> tuple[IntArray, BoolArray]:
    width = max((len(c) for c in clauses), default=1)
    atoms = np.full((len(clauses), width), h, dtype=np.int64)
    signs = np.ones((len(clauses), width), dtype=bool)
    for i, c in enumerate(clauses):
        for j, (a, s) in enumerate(c):
            atoms[i, j], signs[i, j] = a, s
    return atoms, signs


@dataclass
class _Color:
    blocks: IntArray
    lits: IntArray
    signs: BoolArray
    inside: BoolArray
    state_vals: BoolArray
    weights: FloatArray
    hard: BoolArray
    incidence: FloatArray


class GibbsKernel(_BlockKernel):
    """Block Gibbs sampling: each block (binary atom or functional block) is drawn from its
    conditional
    given its Markov blanket; blocks of one colour of a greedy graph colouring are updated together.
    """

    def __init__(self, net: ReducedNetwork, world: int = 0) -> None:
        super().__init__(net, world)
        blocks, h = self.blocks, self.h
        pat_blocks = [
            sorted(
                {int(b) for b in blocks.of_atom[np.minimum(net.atoms[u], h + 1)].ravel() if b >= 0}
            )
            for u in self.used
        ]
        adj: list[set[int]] = [set() for _ in range(blocks.size)]
        for bs in pat_blocks:
            for b in bs:
                adj[b].update(x for x in bs if x != b)
        color = np.full(blocks.size, -1)
        for b in sorted(range(blocks.size), key=lambda x: -len(adj[x])):
            taken = {color[x] for x in adj[b]}
            color[b] = next(c for c in range(blocks.size + 1) if c not in taken)
        k = blocks.states.shape[1]
        self.colors = []
        for c in range(int(color.max()) + 1 if blocks.size else 0):
            members = np.flatnonzero(color == c)
            where = {int(b): i for i, b in enumerate(members)}
            pick = [(j, where[b]) for j, bs in enumerate(pat_blocks) for b in bs if b in where]
            p_idx = self.used[[j for j, _ in pick]] if pick else np.zeros(0, dtype=np.int64)
            p_blk = np.array([i for _, i in pick], dtype=np.int64)
            lits = net.atoms[p_idx]
            owner = members[p_blk]
            inside = blocks.of_atom[np.minimum(lits, h + 1)] == owner[:, None, None]
            pos = blocks.pos_of_atom[np.minimum(lits, h + 1)]
            state_vals = blocks.states[
                owner[:, None, None, None], np.arange(k)[None, :, None, None], pos[:, None]
            ]
            incidence = np.zeros((len(p_idx), len(members)))
            incidence[np.arange(len(p_idx)), p_blk] = 1.0
            self.colors.append(
                _Color(
                    members,
                    lits,
                    net.signs[p_idx],
                    inside,
                    state_vals,
                    self.weights[p_idx],
                    self.hard[p_idx],
                    incidence,
                )
            )

    def init(self, rng: np.random.Generator, chains: int) -> IntArray:
        return self.satisfy_hard(self.random_state(rng, chains), rng)

    def step(self, state: IntArray, rng: np.random.Generator) -> IntArray:
        state = state.copy()
        k = self.blocks.states.shape[1]
        for col in self.colors:
            worlds = self.worlds(state)
            current = worlds[:, col.lits]
            vals = np.where(col.inside[None, :, None], col.state_vals[None], current[:, :, None])
            truth = (vals == col.signs[None, :, None]).any(-1).all(-1)
            energy = np.einsum("cpk,pm->cmk", truth * col.weights[None, :, None], col.incidence)
            broken = (
                np.einsum(
                    "cpk,pm->cmk", (~truth & col.hard[None, :, None]).astype(float), col.incidence
                )
                > 0
            )
            invalid = np.arange(k)[None, :] >= self.blocks.nstates[col.blocks][:, None]
            energy = np.where(broken | invalid[None], -np.inf, energy)
            stuck = np.isneginf(energy).all(-1)
            draw = np.argmax(energy + rng.gumbel(size=energy.shape), axis=-1)
            state[:, col.blocks] = np.where(stuck, state[:, col.blocks], draw)
        return state


class MCSATKernel(_BlockKernel):
    """MC-SAT (Poon & Domingos 2006): slice sampling over the formulas' constraints.

    Each step keeps every satisfied positive-weight formula (and every falsified negative-weight
    one,
    as its negation) with probability ``1 − exp(−|w|)``, plus all hard ones, then moves within the
    solutions of the kept constraints with SampleSAT's annealing moves at a fixed temperature.  The
    proposals are symmetric, so the final state — kept only if it satisfies every constraint,
    otherwise
    the chain stays — is a reversible move for the uniform distribution over the solutions.
    """

    def __init__(
        self,
        net: ReducedNetwork,
        world: int = 0,
        sat_steps: int | None = None,
        temperature: float = 0.5,
    ) -> None:
        super().__init__(net, world)
        clauses: list[list[tuple[int, bool]]] = []
        owner: list[int] = []
        kinds: list[int] = []
        probs: list[float] = []
        patterns: list[int] = []
        for u in self.used:
            base = _clauses(net, int(u))
            w = float(self.weights[u])
            if self.hard[u]:
                kind, cl, prob = 0, base, 1.0
            elif w > 0:
                kind, cl, prob = 1, base, -np.expm1(-w)
            else:
                kind, cl, prob = -1, _negated(base), -np.expm1(w)
            c_id = len(kinds)
            kinds.append(kind)
            probs.append(prob)
            patterns.append(int(u))
            clauses.extend(cl)
            owner.extend([c_id] * len(cl))
        self.clauses = _flatten(clauses, self.h)
        self.owner = np.asarray(owner, dtype=np.int64)
        self.kinds = np.asarray(kinds, dtype=np.int64)
        self.probs = np.asarray(probs, dtype=float)
        self.patterns = np.asarray(patterns, dtype=np.int64)
        self.sat_steps = sat_steps if sat_steps is not None else max(10, 4 * self.blocks.size)
        self.temperature = temperature

    def init(self, rng: np.random.Generator, chains: int) -> IntArray:
        return self.satisfy_hard(self.random_state(rng, chains), rng)

    def step(self, state: IntArray, rng: np.random.Generator) -> IntArray:
        if len(self.kinds) == 0:
            return self.random_state(rng, state.shape[0])
        worlds = self.worlds(state)
        truth = (
            self.net.truth(worlds)[:, self.patterns]
            if len(self.patterns)
            else np.zeros((state.shape[0], 0), bool)
        )
        coin = rng.random(truth.shape) < self.probs[None]
        keep = (self.kinds == 0)[None] | (coin & np.where(self.kinds[None] > 0, truth, ~truth))
        active = keep[:, self.owner]
        moved, cost = self._metropolis(
            state, self.clauses, active, rng, self.sat_steps, self.temperature
        )
        return np.where((cost == 0)[:, None], moved, state)
