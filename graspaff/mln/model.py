"""The :class:`MLN` container: predicates, domains, (template) formulas and weights."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from itertools import product
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from .errors import MLNError, read_source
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
    Term,
    Var,
    atoms_of,
    children,
    format_formula,
    map_terms,
)
from .syntax import ParsedMLN, normalise_grammar, parse_mln_text

if TYPE_CHECKING:
    from .database import Database

__all__ = ["MLN", "variable_domains"]

Domains = dict[str, tuple[str, ...]]


def variable_domains(node: Node, predicates: Mapping[str, Predicate]) -> dict[str, str]:
    """Domain name of every variable (free, template or existential) from its argument positions."""
    out: dict[str, str] = {}
    for atom in atoms_of(node):
        pred = predicates.get(atom.pred)
        if pred is None:
            raise MLNError(f"undeclared predicate {atom.pred!r}")
        if len(pred.domains) != len(atom.args):
            raise MLNError(f"{atom.pred} takes {len(pred.domains)} arguments, got {len(atom.args)}")
        for term, dom in zip(atom.args, pred.domains, strict=True):
            if isinstance(term, Var) and out.setdefault(term.name, dom) != dom:
                raise MLNError(
                    f"variable {term.name!r} is used with domains {out[term.name]!r} and {dom!r}"
                )
    return out


def _equalities(node: Node) -> list[Equal]:
    """All equalities of ``node`` (depth-first, left to right)."""
    if isinstance(node, Equal):
        return [node]
    out: list[Equal] = []
    _collect_equalities(node, out)
    return out


def _collect_equalities(node: Node, out: list[Equal]) -> None:
    for sub in children(node):
        if isinstance(sub, Equal):
            out.append(sub)
        elif not isinstance(sub, Atom):
            _collect_equalities(sub, out)


def _map_atoms(node: Node, fn: dict[int, Node]) -> Node:
    """Replace atoms by position (depth-first index) with the given nodes."""
    counter = iter(range(1 << 30))

    def walk(n: Node) -> Node:
        if isinstance(n, Atom):
            k = next(counter)
            return fn.get(k, n)
        if isinstance(n, Equal):
            return n
        if isinstance(n, Not):
            return Not(walk(n.arg))
        if isinstance(n, And):
            return And(tuple(walk(a) for a in n.args))
        if isinstance(n, Or):
            return Or(tuple(walk(a) for a in n.args))
        if isinstance(n, Implies):
            return Implies(walk(n.left), walk(n.right))
        if isinstance(n, Iff):
            return Iff(walk(n.left), walk(n.right))
        return Exists(n.variables, walk(n.body))

    return walk(node)


def _unique_combination(
    unique: Sequence[str],
    var_dom: Mapping[str, str],
    rank: Mapping[str, Mapping[str, int]],
    value: Mapping[str, str],
) -> bool:
    """Whether a template binding is one of pracmln's ``#unique`` expansions: the listed
    variables of one domain take distinct values, rising in domain order along the listing."""
    last: dict[str, int] = {}
    for u in unique:
        dom, index = var_dom[u], rank[u][value[u]]
        if index <= last.get(dom, -1):
            return False
        last[dom] = index
    return True


def _fmt_weight(w: float, precision: int | None) -> str:
    text = repr(float(w)) if precision is None else f"{w:.{precision}f}"
    return f"{text:<10}"


class MLN:
    """A Markov logic network: typed predicates, declared domains and weighted formulas (maybe
    templates).

    Instances are treated as immutable; :meth:`with_weights` and :func:`graspaff.mln.learn` return
    new ones.
    """

    def __init__(
        self,
        predicates: Iterable[Predicate],
        formulas: Iterable[Formula] = (),
        domains: Mapping[str, Sequence[str]] | None = None,
        grammar: str = "PRAC",
    ) -> None:
        self.predicates: dict[str, Predicate] = {p.name: p for p in predicates}
        self.formulas: list[Formula] = list(formulas)
        self.domains: Domains = {k: tuple(v) for k, v in (domains or {}).items()}
        self.grammar = normalise_grammar(grammar)
        self._variable_domains = [variable_domains(f.body, self.predicates) for f in self.formulas]

    # -- construction ------------------------------------------------------------------------
    @classmethod
    def from_text(
        cls,
        text: str,
        grammar: str = "PRAC",
        source: str = "<string>",
        predicates_text: str | None = None,
    ) -> MLN:
        """Parse ``.mln`` text (optionally preceded by a separate predicate-declaration text)."""
        parsed = ParsedMLN()
        if predicates_text is not None:
            parse_mln_text(predicates_text, grammar, "<predicates>", parsed)
        parse_mln_text(text, grammar, source, parsed)
        return cls(parsed.predicates, parsed.formulas, parsed.domains, grammar)

    @classmethod
    def from_file(
        cls,
        path: str | Path | Sequence[str | Path],
        grammar: str = "PRAC",
        predicates_file: str | Path | None = None,
    ) -> MLN:
        """Read one ``.mln`` file, or several concatenated (e.g. ``predicate.txt`` then
        ``formula.txt``)."""
        paths = [path] if isinstance(path, (str, Path)) else list(path)
        if predicates_file is not None:
            paths.insert(0, predicates_file)
        parsed = ParsedMLN()
        for p in paths:
            parse_mln_text(read_source(p), grammar, str(p), parsed)
        return cls(parsed.predicates, parsed.formulas, parsed.domains, grammar)

    # -- access ------------------------------------------------------------------------------
    @property
    def weights(self) -> NDArray[np.float64]:
        return np.array([f.weight for f in self.formulas], dtype=float)

    def with_weights(self, weights: Sequence[float] | NDArray[np.float64]) -> MLN:
        """Copy with new formula weights (hard formulas keep ``inf``)."""
        if len(weights) != len(self.formulas):
            raise MLNError(f"expected {len(self.formulas)} weights, got {len(weights)}")
        formulas = [
            f if f.hard else Formula(f.body, float(w), f.fixweight, f.unique)
            for f, w in zip(self.formulas, weights, strict=True)
        ]
        return MLN(self.predicates.values(), formulas, self.domains, self.grammar)

    def copy(
        self,
        formulas: Iterable[Formula] | None = None,
        domains: Mapping[str, Sequence[str]] | None = None,
    ) -> MLN:
        return MLN(
            self.predicates.values(),
            self.formulas if formulas is None else formulas,
            self.domains if domains is None else domains,
            self.grammar,
        )

    def format(self, formula: Formula | Node) -> str:
        body = formula.body if isinstance(formula, Formula) else formula
        return format_formula(body, self.grammar)

    def variable_domains_of(self, index: int) -> dict[str, str]:
        """Domain name of every variable of formula ``index`` (see :func:`variable_domains`)."""
        return self._variable_domains[index]

    # -- domains and templates ---------------------------------------------------------------
    def collect_domains(self, databases: Iterable[Database] = ()) -> Domains:
        """Union of declared domains, formula constants and database constants (as pracmln)."""
        doms: dict[str, dict[str, None]] = {}
        for p in self.predicates.values():
            for d in p.domains:
                doms.setdefault(d, {})
        for name, values in self.domains.items():
            doms.setdefault(name, {}).update(dict.fromkeys(values))
        for i, f in enumerate(self.formulas):
            var_dom = self._variable_domains[i]
            for atom in atoms_of(f.body):
                for term, dom in zip(atom.args, self.predicates[atom.pred].domains, strict=True):
                    if isinstance(term, Const):
                        doms[dom].setdefault(term.name)
            for eq in _equalities(f.body):
                for a, b in ((eq.left, eq.right), (eq.right, eq.left)):
                    if isinstance(a, Const) and isinstance(b, Var) and b.name in var_dom:
                        doms[var_dom[b.name]].setdefault(a.name)
        for db in databases:
            for name, extra in db.domains.items():
                doms.setdefault(name, {}).update(dict.fromkeys(extra))
            for pred, args in db.evidence:
                for c, dom in zip(args, self.predicates[pred].domains, strict=True):
                    doms[dom].setdefault(c)
        return {k: tuple(v) for k, v in doms.items()}

    def expand(self, domains: Mapping[str, Sequence[str]]) -> list[Formula]:
        """Expand ``*atom`` and ``+?var`` templates over ``domains``.

        ``#unique{+?a,+?b}`` expands as pracmln 1.2.4: the listed variables that share a domain
        take every *combination* of distinct values of it (``itertools.combinations`` in domain
        order, given to the variables in the order they are listed); a listed variable alone in
        its domain, and every unlisted one, takes every value."""
        out: list[Formula] = []
        for f in self.formulas:
            if not f.is_template:
                out.append(f)
                continue
            out.extend(self._expand_one(f, domains))
        return out

    def _expand_one(self, f: Formula, domains: Mapping[str, Sequence[str]]) -> list[Formula]:
        atoms = list(atoms_of(f.body))
        starred = [i for i, a in enumerate(atoms) if a.star]
        variants: list[Node] = []
        for signs in product((True, False), repeat=len(starred)):
            repl: dict[int, Node] = {}
            for i, positive in zip(starred, signs, strict=True):
                plain = Atom(atoms[i].pred, atoms[i].args)
                repl[i] = plain if positive else Not(plain)
            variants.append(_map_atoms(f.body, repl) if starred else f.body)
        var_dom = variable_domains(f.body, self.predicates)
        plus: list[str] = []
        for a in atoms:
            for t in a.args:
                if isinstance(t, Var) and t.plus and t.name not in plus:
                    plus.append(t.name)
        missing = [u for u in f.unique if u not in plus]
        if missing:
            raise MLNError(f"#unique names {missing} that are not +variables of {self.format(f)}")
        values = [domains.get(var_dom[v], ()) for v in plus]
        combos = list(product(*values))
        if f.unique:
            rank = {u: {v: i for i, v in enumerate(values[plus.index(u)])} for u in f.unique}
            combos = [
                c
                for c in combos
                if _unique_combination(f.unique, var_dom, rank, dict(zip(plus, c, strict=True)))
            ]
        out = []
        for body in variants:
            for combo in combos:
                binding = dict(zip(plus, combo, strict=True))

                def bind(t: Term, binding: dict[str, str] = binding) -> Term:
                    return Const(binding[t.name]) if isinstance(t, Var) and t.plus else t

                out.append(Formula(map_terms(body, bind), f.weight, f.fixweight))
        return out

    # -- writing -----------------------------------------------------------------------------
    def to_text(self, precision: int | None = None, include_domains: bool = True) -> str:
        """pracmln-format text; weights written exactly (shortest repr) unless ``precision`` is
        given."""
        lines: list[str] = []
        if include_domains and any(self.domains.values()):
            lines.append("// domain declarations")
            lines.extend(f"{k} = {{{', '.join(v)}}}" for k, v in self.domains.items() if v)
            lines.append("")
        lines.append("// predicate declarations")
        lines.extend(p.declaration() for p in self.predicates.values())
        lines.append("")
        lines.append("// formulas")
        prefix = "+?" if self.grammar == "PRAC" else "+"
        for f in self.formulas:
            if f.unique:
                lines.append("#unique{" + ",".join(prefix + u for u in f.unique) + "}")
            if f.fixweight:
                lines.append("#fixweight")
            text = format_formula(f.body, self.grammar)
            lines.append(f"{text}." if f.hard else f"{_fmt_weight(f.weight, precision)}  {text}")
        return "\n".join(lines) + "\n"

    def write(self, path: str | Path, precision: int | None = None) -> None:
        Path(path).write_text(self.to_text(precision), encoding="utf-8")

    def __repr__(self) -> str:
        n_p, n_f = len(self.predicates), len(self.formulas)
        return f"MLN({n_p} predicates, {n_f} formulas, grammar={self.grammar!r})"
