"""Vectorised grounding: atom index space, functional blocks and formulas compiled to index/sign
arrays.

Formulas that share a *skeleton* (the same formula up to its constants) are grounded together: each
skeleton is converted to CNF once and its ground formulas become one integer array ``atoms[G, C,
L]``
(ground formula × clause × literal) with shared literal signs ``signs[C, L]``.  Worlds are boolean
vectors over the atoms, extended by two constant columns (``FALSE``, ``TRUE``) used for padding and
for
ground equalities, so evaluating every ground formula in many worlds is one gather and two
reductions.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray
from scipy import sparse

from .database import Database
from .errors import MLNError, MLNEvidenceError
from .logic import (
    And,
    Atom,
    Const,
    Equal,
    Exists,
    Formula,
    Iff,
    Implies,
    Node,
    Not,
    Or,
    Predicate,
    Slot,
    Term,
    Var,
    atoms_of,
    free_variables,
    substitute,
    to_cnf,
)
from .model import MLN, variable_domains

__all__ = ["AtomSpace", "BlockTable", "FormulaGroup", "GroundModel", "ground_mln"]

IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class BlockTable:
    """Groups of atoms updated together: a binary atom, or a functional block (one-hot states).

    ``atoms[b, j]`` (pad ``-1``), ``states[b, k, j]`` the value of the j-th atom in state k,
    ``nstates[b]``; ``of_atom``/``pos_of_atom`` map an atom back to its block and position.
    """

    atoms: IntArray
    states: BoolArray
    nstates: IntArray
    of_atom: IntArray
    pos_of_atom: IntArray

    @classmethod
    def build(cls, groups: Sequence[tuple[Sequence[int], str]], n_atoms: int) -> BlockTable:
        """``groups``: (atom ids, kind) with kind ``"binary"``, ``"one"`` (exactly one) or
        ``"atmost"``."""
        amax = max((len(a) for a, _ in groups), default=1)
        kmax = 2
        tables = []
        for atoms, kind in groups:
            k = len(atoms)
            if kind == "binary":
                table = np.array([[False], [True]])
            else:
                table = np.eye(k, dtype=bool)
                if kind == "atmost":
                    table = np.vstack([table, np.zeros((1, k), dtype=bool)])
            tables.append(table)
            kmax = max(kmax, table.shape[0])
        nb = len(groups)
        atoms_arr = np.full((nb, amax), -1, dtype=np.int64)
        states = np.zeros((nb, kmax, amax), dtype=bool)
        nstates = np.zeros(nb, dtype=np.int64)
        of_atom = np.full(n_atoms + 2, -1, dtype=np.int64)
        pos = np.zeros(n_atoms + 2, dtype=np.int64)
        for b, ((atoms, _), table) in enumerate(zip(groups, tables, strict=True)):
            atoms_arr[b, : len(atoms)] = atoms
            states[b, : table.shape[0], : table.shape[1]] = table
            nstates[b] = table.shape[0]
            of_atom[list(atoms)] = b
            pos[list(atoms)] = np.arange(len(atoms))
        return cls(atoms_arr, states, nstates, of_atom, pos)

    @property
    def size(self) -> int:
        return int(self.atoms.shape[0])

    def observed_states(self, worlds: BoolArray) -> IntArray:
        """State index of every block in every world ``[W, nb]`` (raises if none fits)."""
        ext = np.concatenate([worlds, np.zeros((worlds.shape[0], 1), dtype=bool)], axis=1)
        vals = ext[:, np.where(self.atoms < 0, worlds.shape[1], self.atoms)]
        match = (vals[:, :, None, :] == self.states[None]).all(-1)
        match &= np.arange(self.states.shape[1])[None, None, :] < self.nstates[None, :, None]
        ok = match.any(-1)
        if not ok.all():
            w, b = np.argwhere(~ok)[0]
            raise MLNEvidenceError(
                f"world {w} violates the functional constraint of block "
                f"{self.atoms[b][self.atoms[b] >= 0].tolist()}"
            )
        return match.argmax(-1)


class AtomSpace:
    """All ground atoms of a set of predicates over fixed domains (row-major per predicate)."""

    def __init__(
        self, predicates: Iterable[Predicate], domains: Mapping[str, Sequence[str]]
    ) -> None:
        self.predicates = list(predicates)
        self.pred_index = {p.name: i for i, p in enumerate(self.predicates)}
        self.domains = {k: tuple(v) for k, v in domains.items()}
        self.const_index = {k: {c: i for i, c in enumerate(v)} for k, v in self.domains.items()}
        for p in self.predicates:
            for d in p.domains:
                if d not in self.domains:
                    raise MLNError(f"domain {d!r} of predicate {p.name} has no values")
        self.shapes = [tuple(len(self.domains[d]) for d in p.domains) for p in self.predicates]
        sizes = [int(np.prod(s)) for s in self.shapes]
        self.offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        self.n_atoms = int(self.offsets[-1])
        self.FALSE = self.n_atoms
        self.TRUE = self.n_atoms + 1
        self.strides = [
            np.array([int(np.prod(s[k + 1 :])) for k in range(len(s))], dtype=np.int64)
            for s in self.shapes
        ]
        self.atom_pred = np.repeat(np.arange(len(self.predicates)), sizes)
        # constants numbered over all domains: domain d's i-th is const_offset[d] + i
        starts = np.cumsum([0, *(len(v) for v in self.domains.values())])
        self.const_offset = {d: int(o) for d, o in zip(self.domains, starts[:-1], strict=True)}
        self.n_consts = int(starts[-1])

    # -- names ---------------------------------------------------------------------------------
    def atom_index(self, pred: str, args: Sequence[str]) -> int:
        p = self.pred_index.get(pred)
        if p is None:
            raise MLNEvidenceError(f"unknown predicate {pred!r}")
        decl = self.predicates[p]
        if len(args) != len(decl.domains):
            raise MLNEvidenceError(f"{pred} takes {len(decl.domains)} arguments, got {len(args)}")
        idx = 0
        for a, d, s in zip(args, decl.domains, self.strides[p], strict=True):
            i = self.const_index[d].get(a)
            if i is None:
                raise MLNEvidenceError(
                    f"unknown constant {a!r} of domain {d!r} in {pred}({','.join(args)})"
                )
            idx += i * int(s)
        return int(self.offsets[p]) + idx

    def atom_args(self, index: int) -> tuple[str, tuple[str, ...]]:
        p = int(self.atom_pred[index])
        decl = self.predicates[p]
        multi = np.unravel_index(index - int(self.offsets[p]), self.shapes[p])
        return decl.name, tuple(
            self.domains[d][int(i)] for d, i in zip(decl.domains, multi, strict=True)
        )

    @cached_property
    def names(self) -> list[str]:
        out: list[str] = []
        for p, decl in enumerate(self.predicates):
            doms = [self.domains[d] for d in decl.domains]
            grid = np.indices(self.shapes[p]).reshape(len(doms), -1).T
            out.extend(
                f"{decl.name}({','.join(doms[k][i] for k, i in enumerate(row))})" for row in grid
            )
        return out

    def predicate_atoms(self, pred: str) -> IntArray:
        p = self.pred_index[pred]
        return np.arange(self.offsets[p], self.offsets[p + 1])

    # -- blocks ----------------------------------------------------------------------------------
    def block_groups(self, functional: bool = True) -> list[tuple[list[int], str]]:
        """Atom groups: functional blocks of ``!``/``?`` predicates (if ``functional``), else
        singletons."""
        groups: list[tuple[list[int], str]] = []
        for p, decl in enumerate(self.predicates):
            ids = np.arange(self.offsets[p], self.offsets[p + 1]).reshape(self.shapes[p])
            if functional and decl.functional is not None:
                rows = np.moveaxis(ids, decl.functional, -1).reshape(
                    -1, self.shapes[p][decl.functional]
                )
                kind = "atmost" if decl.soft else "one"
                groups.extend((row.tolist(), kind) for row in rows)
            else:
                groups.extend(([int(i)], "binary") for i in ids.ravel())
        return groups

    @cached_property
    def blocks(self) -> BlockTable:
        return BlockTable.build(self.block_groups(True), self.n_atoms)

    @cached_property
    def binary_blocks(self) -> BlockTable:
        return BlockTable.build(self.block_groups(False), self.n_atoms)

    # -- evidence --------------------------------------------------------------------------------
    def evidence_matrix(self, databases: Sequence[Database]) -> NDArray[np.float64]:
        """``[B, n_atoms]`` truth values from :class:`~graspaff.mln.database.Database` objects, NaN
        = unknown."""
        out = np.full((len(databases), self.n_atoms), np.nan)
        for b, db in enumerate(databases):
            evidence = db.evidence
            if evidence:
                idx = [self.atom_index(pred, args) for (pred, args) in evidence]
                out[b, idx] = list(evidence.values())
        return out


@dataclass(frozen=True)
class FormulaGroup:
    """Ground formulas sharing one CNF skeleton: ``atoms[G, C, L]``, ``signs[C, L]``, ``fid[G]``.

    Skeletons with ``EXIST`` also carry what a world lacking some constants needs (pracmln
    expands an ``EXIST`` over the constants a world has): ``free[G, V]`` the constants (numbered
    as in ``AtomSpace.const_offset``) of each ground formula's free variables, and per literal
    the constants ``EXIST`` expansions put into it, ``bound[C, L, D]`` (outermost first, pad
    ``n_consts``), with ``bound_truth[C, L, D]`` the literal's truth in a world lacking that
    constant (see :func:`_expand_exists_tagged`)."""

    atoms: IntArray
    signs: BoolArray
    fid: IntArray
    preds: IntArray
    free: IntArray | None = None
    bound: IntArray | None = None
    bound_truth: BoolArray | None = None

    @property
    def size(self) -> int:
        return int(self.atoms.shape[0])

    @property
    def max_clauses_per_predicate(self) -> int:
        """Upper bound of the number of clauses a single atom (or block) can occur in."""
        best = 1
        for p in np.unique(self.preds[self.preds >= 0]):
            best = max(best, int((self.preds == p).any(-1).sum()))
        return best

    def truth(self, ext_worlds: BoolArray) -> BoolArray:
        """Truth ``[W, G]`` in worlds given as extended vectors ``[W, n_atoms + 2]``."""
        return (ext_worlds[:, self.atoms] == self.signs).any(-1).all(-1)


def extend(worlds: BoolArray) -> BoolArray:
    """Append the constant FALSE and TRUE columns."""
    w = worlds.shape[0]
    return np.concatenate(
        [worlds, np.zeros((w, 1), dtype=bool), np.ones((w, 1), dtype=bool)], axis=1
    )


def _skeleton(node: Node, consts: list[str]) -> Node:
    def term(t: Term) -> Term:
        if isinstance(t, Const):
            consts.append(t.name)
            return Slot(len(consts) - 1)
        return t

    if isinstance(node, Atom):
        return Atom(node.pred, tuple(term(a) for a in node.args))
    if isinstance(node, Equal):
        left = term(node.left)
        return Equal(left, term(node.right))
    if isinstance(node, Not):
        return Not(_skeleton(node.arg, consts))
    if isinstance(node, And):
        return And(tuple(_skeleton(a, consts) for a in node.args))
    if isinstance(node, Or):
        return Or(tuple(_skeleton(a, consts) for a in node.args))
    if isinstance(node, Implies):
        left_s = _skeleton(node.left, consts)
        return Implies(left_s, _skeleton(node.right, consts))
    if isinstance(node, Iff):
        left_s = _skeleton(node.left, consts)
        return Iff(left_s, _skeleton(node.right, consts))
    return Exists(node.variables, _skeleton(node.body, consts))


@dataclass(frozen=True, slots=True)
class _Bound(Const):
    """A constant an ``EXIST`` expansion put in place of its variable (of domain ``domain``), at
    ``EXIST`` nesting ``depth`` (0 outermost); ``missing``: the truth of a literal over it in a
    world lacking the constant."""

    domain: str = ""
    depth: int = 0
    missing: bool = False


def _has_exists(node: Node) -> bool:
    if isinstance(node, Exists):
        return True
    if isinstance(node, (Atom, Equal)):
        return False
    if isinstance(node, Not):
        return _has_exists(node.arg)
    if isinstance(node, (And, Or)):
        return any(_has_exists(a) for a in node.args)
    return _has_exists(node.left) or _has_exists(node.right)


def _expand_exists_tagged(
    node: Node,
    domain_of: Mapping[str, str],
    space: AtomSpace,
    positive: bool = True,
    depth: int = 0,
) -> Node:
    """Replace ``EXIST ?x (f)`` by the disjunction of ``f`` over the domain of ``?x``, with the
    constants as :class:`_Bound`.

    A world lacking constant ``c`` has the disjunction without ``f(c)`` (pracmln grounds each
    world over its own constants).  Making every literal over ``c`` in the copy ``f(c)`` false
    (under an even number of negations; true under an odd one, where the disjunction is a
    conjunction in negation normal form) gives the same truth: that copy then implies (is implied
    by) every other copy, so it no longer counts."""
    if isinstance(node, Exists):
        body = _expand_exists_tagged(node.body, domain_of, space, positive, depth + 1)
        disjuncts: list[Node] = [body]
        for var in node.variables:
            dom = domain_of[var]
            disjuncts = [
                substitute(d, {var: _Bound(v, dom, depth, not positive)})
                for d in disjuncts
                for v in space.domains[dom]
            ]
        if not disjuncts:
            raise MLNError("EXIST over an empty domain")
        return disjuncts[0] if len(disjuncts) == 1 else Or(tuple(disjuncts))
    if isinstance(node, (Atom, Equal)):
        return node
    if isinstance(node, Not):
        return Not(_expand_exists_tagged(node.arg, domain_of, space, not positive, depth))
    if isinstance(node, (And, Or)):
        args = tuple(_expand_exists_tagged(a, domain_of, space, positive, depth) for a in node.args)
        return And(args) if isinstance(node, And) else Or(args)
    if isinstance(node, Implies):
        left = _expand_exists_tagged(node.left, domain_of, space, not positive, depth)
        return Implies(left, _expand_exists_tagged(node.right, domain_of, space, positive, depth))
    if _has_exists(node):  # an equivalence: each side in both directions, each with its sign
        both = And((Implies(node.left, node.right), Implies(node.right, node.left)))
        return _expand_exists_tagged(both, domain_of, space, positive, depth)
    return node


class _Grounder:
    def __init__(self, space: AtomSpace, predicates: Mapping[str, Predicate]) -> None:
        self.space = space
        self.predicates = predicates
        self.gid: dict[str, int] = {}
        for values in space.domains.values():
            for c in values:
                self.gid.setdefault(c, len(self.gid))

    def global_id(self, name: str) -> int:
        return self.gid.setdefault(name, len(self.gid))

    def group(self, skeleton: Node, fids: list[int], consts: list[list[str]]) -> FormulaGroup:
        space = self.space
        var_dom = variable_domains(skeleton, self.predicates)
        body = _expand_exists_tagged(skeleton, var_dom, space)
        free = free_variables(body)
        for v in free:
            if v not in var_dom:
                raise MLNError(f"cannot infer the domain of variable {v!r} (it occurs in no atom)")
        sizes = [len(space.domains[var_dom[v]]) for v in free]
        n_g = int(np.prod(sizes)) if free else 1
        grid = (
            np.indices(sizes).reshape(len(free), -1) if free else np.zeros((0, 1), dtype=np.int64)
        )
        var_row = {v: grid[i][None, :] for i, v in enumerate(free)}
        table = np.array(consts, dtype=object).reshape(len(fids), -1)
        slot_dom: dict[int, str] = {}
        for atom in atoms_of(body):
            for t, d in zip(atom.args, self.predicates[atom.pred].domains, strict=True):
                if isinstance(t, Slot):
                    slot_dom[t.index] = d

        def slot_index(k: int) -> IntArray:
            index = space.const_index[slot_dom[k]]
            return np.array([index[c] for c in table[:, k]], dtype=np.int64)[:, None]

        def gid_of(t: Term) -> IntArray:
            if isinstance(t, Slot):
                return np.array([self.global_id(c) for c in table[:, t.index]], dtype=np.int64)[
                    :, None
                ]
            if isinstance(t, Const):
                return np.array([[self.global_id(t.name)]])
            dom = space.domains[var_dom[t.name]]
            ids = np.array([self.global_id(c) for c in dom], dtype=np.int64)
            return ids[var_row[t.name]]

        clauses = to_cnf(body)
        n_c = len(clauses)
        n_l = max(len(c) for c in clauses)
        n_f = len(fids)
        atoms = np.full((n_f, n_g, n_c, n_l), space.FALSE, dtype=np.int64)
        signs = np.ones((n_c, n_l), dtype=bool)
        preds = np.full((n_c, n_l), -1, dtype=np.int64)
        tags: dict[tuple[int, int], list[_Bound]] = {}
        for c, clause in enumerate(clauses):
            for j, (positive, lit) in enumerate(clause):
                signs[c, j] = positive
                args = lit.args if isinstance(lit, Atom) else (lit.left, lit.right)
                tagged = sorted({t for t in args if isinstance(t, _Bound)}, key=lambda t: t.depth)
                if tagged:
                    tags[c, j] = tagged
                if isinstance(lit, Equal):
                    same = gid_of(lit.left) == gid_of(lit.right)
                    atoms[:, :, c, j] = np.where(same, space.TRUE, space.FALSE)
                    continue
                p = space.pred_index[lit.pred]
                preds[c, j] = p
                idx: IntArray | int = int(space.offsets[p])
                for t, d, s in zip(
                    lit.args, self.predicates[lit.pred].domains, space.strides[p], strict=True
                ):
                    if isinstance(t, Var):
                        part: IntArray | int = var_row[t.name]
                    elif isinstance(t, Slot):
                        part = slot_index(t.index)
                    else:
                        part = space.const_index[d][t.name]
                    idx = idx + part * int(s)
                atoms[:, :, c, j] = idx
        fid = np.repeat(np.asarray(fids, dtype=np.int64), n_g)
        flat = atoms.reshape(n_f * n_g, n_c, n_l)
        if not tags:
            return FormulaGroup(flat, signs, fid, preds)
        depth = max(len(b) for b in tags.values())
        bound = np.full((n_c, n_l, depth), space.n_consts, dtype=np.int64)
        bound_truth = np.zeros((n_c, n_l, depth), dtype=bool)
        for (c, j), consts_of in tags.items():
            for k, t in enumerate(consts_of):
                bound[c, j, k] = space.const_offset[t.domain] + space.const_index[t.domain][t.name]
                bound_truth[c, j, k] = t.missing
        free_cols = np.zeros((n_g, len(free)), dtype=np.int64)
        for i, v in enumerate(free):
            free_cols[:, i] = space.const_offset[var_dom[v]] + grid[i]
        return FormulaGroup(
            flat, signs, fid, preds, np.tile(free_cols, (n_f, 1)), bound, bound_truth
        )


class GroundModel:
    """An MLN grounded over fixed domains: atom space, formula groups, weights and flags."""

    def __init__(self, mln: MLN, formulas: Sequence[Formula], space: AtomSpace) -> None:
        self.mln = mln
        self.formulas = list(formulas)
        self.space = space
        self.weights = np.array([f.weight for f in self.formulas], dtype=float)
        self.hard = np.isinf(self.weights)
        self.fixed = np.array([f.fixweight for f in self.formulas], dtype=bool) | self.hard
        grounder = _Grounder(space, mln.predicates)
        by_skeleton: dict[Node, tuple[list[int], list[list[str]]]] = {}
        for i, f in enumerate(self.formulas):
            consts: list[str] = []
            skel = _skeleton(f.body, consts)
            ids, tables = by_skeleton.setdefault(skel, ([], []))
            ids.append(i)
            tables.append(consts)
        self.groups = [grounder.group(s, ids, tables) for s, (ids, tables) in by_skeleton.items()]

    @property
    def n_formulas(self) -> int:
        return len(self.formulas)

    def counts(self, worlds: BoolArray) -> NDArray[np.float64]:
        """Number of true groundings of every formula in every world: ``[W, F]``."""
        ext = extend(np.asarray(worlds, dtype=bool))
        out = np.zeros((ext.shape[0], self.n_formulas))
        for g in self.groups:
            incidence = sparse.csr_matrix(
                (np.ones(g.size), (np.arange(g.size), g.fid)), shape=(g.size, self.n_formulas)
            )
            out += np.asarray((incidence.T @ g.truth(ext).T.astype(float)).T)
        return out

    @cached_property
    def groundings(self) -> NDArray[np.float64]:
        """Number of groundings of every formula."""
        out = np.zeros(self.n_formulas)
        for g in self.groups:
            out += np.bincount(g.fid, minlength=self.n_formulas)
        return out

    def log_potential(
        self, worlds: BoolArray, weights: NDArray[np.float64] | None = None
    ) -> NDArray[np.float64]:
        """Unnormalised log-probability ``Σ w·n(x)`` (``-inf`` where a hard formula is violated)."""
        w = self.weights if weights is None else weights
        n = self.counts(worlds)
        soft = n[:, ~self.hard] @ w[~self.hard]
        violated = (n[:, self.hard] < self.groundings[self.hard]).any(axis=1)
        return np.where(violated, -np.inf, soft)


#: The most ground formulas a model may have before grounding is refused (each costs a few
#: hundred bytes); ``max_groundings`` or ``$GRASPAFF_MLN_MAX_GROUNDINGS`` raises it.
MAX_GROUNDINGS = 20_000_000


def grounding_sizes(mln: MLN, domains: Mapping[str, Sequence[str]]) -> list[int]:
    """How many ground formulas each formula (template expansions included) would make over
    ``domains``, computed from the domain sizes without grounding anything."""
    sizes = []
    for i, f in enumerate(mln.formulas):
        var_dom = mln.variable_domains_of(i)
        n = 2 ** sum(1 for a in atoms_of(f.body) if a.star)
        for dom in var_dom.values():
            n *= len(domains.get(dom, ()))
        sizes.append(n)
    return sizes


def ground_mln(
    mln: MLN, domains: Mapping[str, Sequence[str]], max_groundings: int | None = None
) -> GroundModel:
    """Expand templates over ``domains`` and ground every formula (vectorised).

    Refused with an :class:`MLNError` that gives the computed size when the model would have
    more than ``max_groundings`` ground formulas (default :data:`MAX_GROUNDINGS`, or
    ``$GRASPAFF_MLN_MAX_GROUNDINGS``)."""
    limit = max_groundings
    if limit is None:
        env = os.environ.get("GRASPAFF_MLN_MAX_GROUNDINGS", "")
        limit = int(env) if env.isdigit() else MAX_GROUNDINGS
    sizes = grounding_sizes(mln, domains)
    if sum(sizes) > limit:
        worst = int(np.argmax(sizes))
        raise MLNError(
            f"grounding would make {sum(sizes):,} ground formulas, over the limit of {limit:,} "
            f"(the largest, formula {worst + 1} {mln.format(mln.formulas[worst])!r}, makes "
            f"{sizes[worst]:,}); raise the limit with --max-groundings N "
            "(or $GRASPAFF_MLN_MAX_GROUNDINGS) if the memory is there"
        )
    space = AtomSpace(mln.predicates.values(), domains)
    return GroundModel(mln, mln.expand(space.domains), space)
