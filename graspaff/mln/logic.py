"""First-order formula AST of MLN formulas, printing, substitution and CNF conversion."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from itertools import product

from .errors import MLNError

__all__ = [
    "And",
    "Atom",
    "Const",
    "Equal",
    "Exists",
    "Formula",
    "Iff",
    "Implies",
    "Literal",
    "Node",
    "Not",
    "Or",
    "Predicate",
    "Slot",
    "Term",
    "Var",
    "atoms_of",
    "expand_exists",
    "format_formula",
    "free_variables",
    "substitute",
    "to_cnf",
]


@dataclass(frozen=True, slots=True)
class Var:
    """A logical variable (``?x`` in PRACGrammar, ``x`` in StandardGrammar); ``plus`` marks ``+?x``
    templates."""

    name: str
    plus: bool = False


@dataclass(frozen=True, slots=True)
class Const:
    """A constant symbol."""

    name: str


@dataclass(frozen=True, slots=True)
class Slot:
    """Placeholder for a constant in a formula skeleton (internal, for grounding)."""

    index: int


Term = Var | Const | Slot


@dataclass(frozen=True, slots=True)
class Atom:
    """``pred(args)``; ``star`` marks the ``*atom`` template (both signs)."""

    pred: str
    args: tuple[Term, ...]
    star: bool = False


@dataclass(frozen=True, slots=True)
class Equal:
    """``left = right`` (``=/=`` is ``Not(Equal)``)."""

    left: Term
    right: Term


@dataclass(frozen=True, slots=True)
class Not:
    arg: Node


@dataclass(frozen=True, slots=True)
class And:
    args: tuple[Node, ...]


@dataclass(frozen=True, slots=True)
class Or:
    args: tuple[Node, ...]


@dataclass(frozen=True, slots=True)
class Implies:
    left: Node
    right: Node


@dataclass(frozen=True, slots=True)
class Iff:
    left: Node
    right: Node


@dataclass(frozen=True, slots=True)
class Exists:
    variables: tuple[str, ...]
    body: Node


Node = Atom | Equal | Not | And | Or | Implies | Iff | Exists
Literal = tuple[bool, Atom | Equal]

_LEVEL = {Iff: 0, Implies: 1, Or: 2, And: 3}


def _level(node: Node) -> int:
    return _LEVEL.get(type(node), 4)


def _term(term: Term, grammar: str) -> str:
    if isinstance(term, Var):
        return ("+" if term.plus else "") + ("?" if grammar == "PRAC" else "") + term.name
    if isinstance(term, Const):
        return term.name
    return f"<slot{term.index}>"


def format_formula(node: Node, grammar: str = "PRAC") -> str:
    """Render ``node`` in pracmln syntax (``!``, ``^``, ``v``, ``=>``, ``<=>``, ``EXIST``)."""

    def child(sub: Node, parent_level: int, strict: bool) -> str:
        text = fmt(sub)
        lvl = _level(sub)
        if lvl < parent_level or (strict and lvl == parent_level):
            return f"({text})"
        return text

    def fmt(n: Node) -> str:
        if isinstance(n, Atom):
            body = f"{n.pred}({','.join(_term(a, grammar) for a in n.args)})"
            return "*" + body if n.star else body
        if isinstance(n, Equal):
            return f"{_term(n.left, grammar)} = {_term(n.right, grammar)}"
        if isinstance(n, Not):
            if isinstance(n.arg, Equal):
                return f"{_term(n.arg.left, grammar)} =/= {_term(n.arg.right, grammar)}"
            inner = fmt(n.arg)
            return "!" + (inner if _level(n.arg) == 4 else f"({inner})")
        if isinstance(n, And):
            return " ^ ".join(child(a, 3, False) for a in n.args)
        if isinstance(n, Or):
            return " v ".join(child(a, 2, False) for a in n.args)
        if isinstance(n, Implies):
            return f"{child(n.left, 1, True)} => {child(n.right, 1, False)}"
        if isinstance(n, Iff):
            return f"{child(n.left, 0, False)} <=> {child(n.right, 0, True)}"
        prefix = "?" if grammar == "PRAC" else ""
        names = ",".join(prefix + v for v in n.variables)
        return f"EXIST {names} ({fmt(n.body)})"

    return fmt(node)


def children(node: Node) -> tuple[Node, ...]:
    if isinstance(node, (And, Or)):
        return node.args
    if isinstance(node, (Implies, Iff)):
        return (node.left, node.right)
    if isinstance(node, Not):
        return (node.arg,)
    if isinstance(node, Exists):
        return (node.body,)
    return ()


def atoms_of(node: Node) -> Iterator[Atom]:
    """All atoms of ``node`` (depth-first, left to right)."""
    if isinstance(node, Atom):
        return iter((node,))
    out: list[Atom] = []
    _collect_atoms(node, out)
    return iter(out)


def _collect_atoms(node: Node, out: list[Atom]) -> None:
    for sub in children(node):
        if isinstance(sub, Atom):
            out.append(sub)
        else:
            _collect_atoms(sub, out)


def terms_of(node: Node) -> Iterator[Term]:
    out: list[Term] = []
    _collect_terms(node, out)
    return iter(out)


def _collect_terms(node: Node, out: list[Term]) -> None:
    if isinstance(node, Atom):
        out.extend(node.args)
    elif isinstance(node, Equal):
        out.append(node.left)
        out.append(node.right)
    else:
        for sub in children(node):
            _collect_terms(sub, out)


def free_variables(node: Node) -> list[str]:
    """Free variables in order of first appearance (existentially bound ones excluded)."""
    seen: dict[str, None] = {}

    def walk(n: Node, bound: frozenset[str]) -> None:
        if isinstance(n, (Atom, Equal)):
            terms = n.args if isinstance(n, Atom) else (n.left, n.right)
            for t in terms:
                if isinstance(t, Var) and t.name not in bound:
                    seen.setdefault(t.name)
            return
        if isinstance(n, Exists):
            walk(n.body, bound | frozenset(n.variables))
            return
        for sub in children(n):
            walk(sub, bound)

    walk(node, frozenset())
    return list(seen)


def map_terms(node: Node, fn: Callable[[Term], Term]) -> Node:
    """Rebuild ``node`` with every term replaced by ``fn(term)``."""
    if isinstance(node, Atom):
        return Atom(node.pred, tuple(fn(a) for a in node.args), node.star)
    if isinstance(node, Equal):
        return Equal(fn(node.left), fn(node.right))
    if isinstance(node, Not):
        return Not(map_terms(node.arg, fn))
    if isinstance(node, And):
        return And(tuple(map_terms(a, fn) for a in node.args))
    if isinstance(node, Or):
        return Or(tuple(map_terms(a, fn) for a in node.args))
    if isinstance(node, Implies):
        return Implies(map_terms(node.left, fn), map_terms(node.right, fn))
    if isinstance(node, Iff):
        return Iff(map_terms(node.left, fn), map_terms(node.right, fn))
    return Exists(node.variables, map_terms(node.body, fn))


def substitute(node: Node, mapping: Mapping[str, Term]) -> Node:
    """Replace free variables by terms (respects ``EXIST`` scoping)."""
    if not mapping:
        return node
    if isinstance(node, Exists):
        inner = {k: v for k, v in mapping.items() if k not in node.variables}
        return Exists(node.variables, substitute(node.body, inner))
    if isinstance(node, (Atom, Equal)):
        return map_terms(node, lambda t: mapping.get(t.name, t) if isinstance(t, Var) else t)
    if isinstance(node, Not):
        return Not(substitute(node.arg, mapping))
    if isinstance(node, And):
        return And(tuple(substitute(a, mapping) for a in node.args))
    if isinstance(node, Or):
        return Or(tuple(substitute(a, mapping) for a in node.args))
    if isinstance(node, Implies):
        return Implies(substitute(node.left, mapping), substitute(node.right, mapping))
    return Iff(substitute(node.left, mapping), substitute(node.right, mapping))


def expand_exists(node: Node, domain_of: Callable[[str, Node], Sequence[str]]) -> Node:
    """Replace ``EXIST ?x (f)`` by the disjunction of ``f`` over the domain of ``?x``."""
    if isinstance(node, Exists):
        body = expand_exists(node.body, domain_of)
        disjuncts: list[Node] = [body]
        for var in node.variables:
            values = domain_of(var, node.body)
            disjuncts = [substitute(d, {var: Const(v)}) for d in disjuncts for v in values]
        if not disjuncts:
            raise MLNError(f"EXIST over an empty domain in {format_formula(node)}")
        return disjuncts[0] if len(disjuncts) == 1 else Or(tuple(disjuncts))
    if isinstance(node, (Atom, Equal)):
        return node
    if isinstance(node, Not):
        return Not(expand_exists(node.arg, domain_of))
    if isinstance(node, And):
        return And(tuple(expand_exists(a, domain_of) for a in node.args))
    if isinstance(node, Or):
        return Or(tuple(expand_exists(a, domain_of) for a in node.args))
    if isinstance(node, Implies):
        return Implies(expand_exists(node.left, domain_of), expand_exists(node.right, domain_of))
    return Iff(expand_exists(node.left, domain_of), expand_exists(node.right, domain_of))


_MAX_CLAUSES = 4096


def to_cnf(node: Node) -> list[list[Literal]]:
    """Conjunctive normal form of an ``EXIST``-free formula as clauses of ``(positive, atom)``
    literals."""

    def nnf(n: Node, positive: bool) -> list[list[Literal]]:
        if isinstance(n, (Atom, Equal)):
            return [[(positive, n)]]
        if isinstance(n, Not):
            return nnf(n.arg, not positive)
        if isinstance(n, Implies):
            return nnf(Or((Not(n.left), n.right)), positive)
        if isinstance(n, Iff):
            both = And((Implies(n.left, n.right), Implies(n.right, n.left)))
            return nnf(both, positive)
        if isinstance(n, Exists):
            raise MLNError("EXIST must be expanded before CNF conversion")
        conj = isinstance(n, And) == positive
        parts = [nnf(a, positive) for a in n.args]
        if conj:
            return [clause for part in parts for clause in part]
        size = 1
        for part in parts:
            size *= len(part)
        if size > _MAX_CLAUSES:
            raise MLNError(f"formula too large for CNF conversion: {format_formula(node)}")
        return [[lit for clause in combo for lit in clause] for combo in product(*parts)]

    return nnf(node, True)


@dataclass(frozen=True, slots=True)
class Predicate:
    """A predicate declaration; ``functional`` is the index of a ``!``/``?`` argument, ``soft``
    marks ``?``."""

    name: str
    domains: tuple[str, ...]
    functional: int | None = None
    soft: bool = False

    def declaration(self) -> str:
        args = [
            d + (("?" if self.soft else "!") if i == self.functional else "")
            for i, d in enumerate(self.domains)
        ]
        return f"{self.name}({','.join(args)})"


@dataclass(frozen=True, slots=True)
class Formula:
    """A weighted formula or formula template; ``weight == inf`` marks a hard formula."""

    body: Node
    weight: float = 0.0
    fixweight: bool = False
    unique: tuple[str, ...] = ()

    @property
    def hard(self) -> bool:
        return self.weight == float("inf")

    @property
    def is_template(self) -> bool:
        return any(a.star for a in atoms_of(self.body)) or any(
            isinstance(t, Var) and t.plus for t in terms_of(self.body)
        )
