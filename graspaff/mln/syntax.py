"""Lexer and parsers for pracmln/Alchemy ``.mln`` and ``.db`` text (PRACGrammar and
StandardGrammar).

Weights are arithmetic expressions evaluated by a tiny recursive-descent parser (never ``eval``).
"""

from __future__ import annotations

import math
import re
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

from .errors import MLNError, MLNSyntaxError, MLNWarning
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
)

__all__ = [
    "GRAMMARS",
    "ParsedDatabase",
    "ParsedMLN",
    "normalise_grammar",
    "parse_databases_text",
    "parse_formula",
    "parse_mln_text",
    "parse_weight",
]

GRAMMARS = ("PRAC", "Standard")

_IDENT = r"[A-Za-z0-9_'\-]+(?:\.[A-Za-z0-9_'\-]+)*"
#: A PRACGrammar identifier: letters (any script), digits and ``_ - ' . : ; $ ~ \ /``, and ``!``
#: after the first character (``ja!_``, ``Grüne``, ``a.b:c``), as pracmln's PRACGrammar allows.
_PRAC_IDENT = r"[\w'\-.:;$~\\/][\w'\-.:;$~\\/!]*"


def _token_pattern(ident: str) -> re.Pattern[str]:
    return re.compile(
        r"(?P<ws>\s+)|(?P<iff><=>)|(?P<implies>=>)|(?P<neq>=/=)|(?P<eq>=)"
        r"|(?P<lparen>\()|(?P<rparen>\))|(?P<comma>,)|(?P<bang>!)|(?P<caret>\^)"
        r"|(?P<plus>\+)|(?P<star>\*)"
        rf"|(?P<var>\?{ident})|(?P<string>\"[^\"\n]*\")|(?P<ident>{ident})|(?P<dot>\.)"
    )


_TOKENS = {"PRAC": _token_pattern(_PRAC_IDENT), "Standard": _token_pattern(_IDENT)}
_DESCR = {
    "iff": "'<=>'",
    "implies": "'=>'",
    "neq": "'=/='",
    "eq": "'='",
    "lparen": "'('",
    "rparen": "')'",
    "comma": "','",
    "bang": "'!'",
    "caret": "'^'",
    "plus": "'+'",
    "star": "'*'",
    "dot": "'.'",
    "end": "end of line",
}


def normalise_grammar(grammar: str) -> str:
    """Map ``"prac"``/``"PRACGrammar"``/``"standard"`` … to ``"PRAC"`` or ``"Standard"``."""
    key = grammar.lower().removesuffix("grammar")
    if key == "prac":
        return "PRAC"
    if key == "standard":
        return "Standard"
    raise MLNError(f"unknown grammar {grammar!r}; use 'PRAC' or 'Standard'")


@dataclass(frozen=True, slots=True)
class _Tok:
    kind: str
    text: str
    col: int


#: How deeply a formula may nest parentheses, negations and quantifiers.
MAX_NESTING = 100


class _Parser:
    """Recursive-descent parser for one formula or ground atom on one line."""

    def __init__(self, text: str, grammar: str, source: str, line: int, col0: int = 1) -> None:
        self.depth = 0
        self.grammar = grammar
        self.source = source
        self.line = line
        self.toks: list[_Tok] = []
        pos = 0
        while pos < len(text):
            m = _TOKENS[grammar].match(text, pos)
            if m is None:
                raise MLNSyntaxError(source, line, col0 + pos, "a formula token", text[pos])
            kind = m.lastgroup or ""
            if kind != "ws":
                self.toks.append(_Tok(kind, m.group(), col0 + pos))
            pos = m.end()
        self.toks.append(_Tok("end", "", col0 + len(text)))
        self.i = 0

    # -- helpers -----------------------------------------------------------------------------
    def peek(self, k: int = 0) -> _Tok:
        return self.toks[min(self.i + k, len(self.toks) - 1)]

    def fail(self, expected: str) -> MLNSyntaxError:
        tok = self.peek()
        return MLNSyntaxError(self.source, self.line, tok.col, expected, tok.text or "end of line")

    def take(self, kind: str, expected: str | None = None) -> _Tok:
        tok = self.peek()
        if tok.kind != kind:
            raise self.fail(expected or _DESCR.get(kind, kind))
        self.i += 1
        return tok

    def is_or(self) -> bool:
        tok = self.peek()
        return tok.kind == "ident" and tok.text == "v"

    # -- terms -------------------------------------------------------------------------------
    def variable_name(self) -> str:
        tok = self.peek()
        if self.grammar == "PRAC" and tok.kind == "var":
            self.i += 1
            return tok.text[1:]
        if self.grammar == "Standard" and tok.kind == "ident" and tok.text[0].islower():
            self.i += 1
            return tok.text
        raise self.fail("a variable")

    def term(self, ground: bool) -> Term:
        tok = self.peek()
        if tok.kind == "plus" and not ground:
            self.i += 1
            return Var(self.variable_name(), plus=True)
        if tok.kind == "var":
            if ground or self.grammar != "PRAC":
                raise self.fail("a constant" if ground else "a term")
            self.i += 1
            return Var(tok.text[1:])
        if tok.kind == "string":
            self.i += 1
            return Const(tok.text)
        if tok.kind == "ident":
            self.i += 1
            if not ground and self.grammar == "Standard" and tok.text[0].islower():
                return Var(tok.text)
            return Const(tok.text)
        raise self.fail("a constant" if ground else "a term")

    def atom(self, ground: bool) -> Atom:
        name = self.take("ident", "a predicate name").text
        self.take("lparen")
        args = [self.term(ground)]
        while self.peek().kind == "comma":
            self.i += 1
            args.append(self.term(ground))
        self.take("rparen", "',' or ')'")
        return Atom(name, tuple(args))

    # -- formulas ----------------------------------------------------------------------------
    def formula(self) -> Node:
        left = self.implies()
        while self.peek().kind == "iff":
            self.i += 1
            left = Iff(left, self.implies())
        return left

    def implies(self) -> Node:
        left = self.disj()
        if self.peek().kind == "implies":
            self.i += 1
            return Implies(left, self.implies())
        return left

    def disj(self) -> Node:
        parts = [self.conj()]
        while self.is_or():
            self.i += 1
            parts.append(self.conj())
        return parts[0] if len(parts) == 1 else Or(tuple(parts))

    def conj(self) -> Node:
        parts = [self.unary()]
        while self.peek().kind == "caret":
            self.i += 1
            parts.append(self.unary())
        return parts[0] if len(parts) == 1 else And(tuple(parts))

    def nest(self) -> None:
        """Enter one more level of nesting; past MAX_NESTING the formula is refused."""
        self.depth += 1
        if self.depth > MAX_NESTING:
            raise self.fail(f"a formula nested at most {MAX_NESTING} levels deep")

    def unary(self) -> Node:
        tok = self.peek()
        if tok.kind == "bang":
            self.i += 1
            self.nest()
            inner = Not(self.unary())
            self.depth -= 1
            return inner
        if tok.kind == "ident" and tok.text in ("EXIST", "EXISTS"):
            self.i += 1
            names = [self.variable_name()]
            while self.peek().kind == "comma":
                self.i += 1
                names.append(self.variable_name())
            self.nest()
            quantified = Exists(tuple(names), self.unary())
            self.depth -= 1
            return quantified
        return self.primary()

    def primary(self) -> Node:
        tok = self.peek()
        if tok.kind == "lparen":
            self.i += 1
            self.nest()
            inner = self.formula()
            self.take("rparen", "')' or a connective")
            self.depth -= 1
            return inner
        if tok.kind == "star":
            self.i += 1
            a = self.atom(False)
            return Atom(a.pred, a.args, star=True)
        if tok.kind == "ident" and self.peek(1).kind == "lparen":
            return self.atom(False)
        if tok.kind in ("ident", "var", "string", "plus"):
            left = self.term(False)
            op = self.peek().kind
            if op not in ("eq", "neq"):
                raise self.fail("'(' of an atom, '=' or '=/='")
            self.i += 1
            eq = Equal(left, self.term(False))
            return eq if op == "eq" else Not(eq)
        raise self.fail("an atom, '!', '(' or EXIST")


def parse_formula(
    text: str, grammar: str = "PRAC", source: str = "<string>", line: int = 1
) -> Node:
    """Parse one formula (no weight, no trailing ``.``)."""
    parser = _Parser(text, normalise_grammar(grammar), source, line)
    node = parser.formula()
    if parser.peek().kind != "end":
        raise parser.fail("a connective or end of line")
    return node


# -- weight expressions ----------------------------------------------------------------------

_FUNCS: dict[str, Callable[..., float]] = {
    "log": math.log,
    "ln": math.log,
    "log10": math.log10,
    "log2": math.log2,
    "exp": math.exp,
    "sqrt": math.sqrt,
    "abs": abs,
    "min": min,
    "max": max,
    "pow": math.pow,
    "logx": lambda x: -100.0 if x == 0 else math.log(x),
}
_NAMES = {"pi": math.pi, "e": math.e, "inf": math.inf, "infinity": math.inf}
_EXPR_TOKEN = re.compile(
    r"\s*(?:(\d+\.?\d*(?:[eE][+-]?\d+)?|\.\d+(?:[eE][+-]?\d+)?)|([A-Za-z_]\w*)|(\*\*|[-+*/^(),])"
    r"|'([^'\n]*)'|\"([^\"\n]*)\")"
)
#: What pracmln's Python weights pass to ``float('...')``: a number, ``inf`` or ``infinity``.
_FLOAT_TEXT = re.compile(
    r"\s*[-+]?(?:\d+\.?\d*(?:[eE][+-]?\d+)?|\.\d+(?:[eE][+-]?\d+)?|inf|infinity)\s*", re.I
)


class _ExprError(Exception):
    pass


def parse_weight(text: str) -> float:
    """Evaluate a numeric weight expression (``log(0.67)``, ``-2.5*3``, ``1/3``, ``inf``, and
    the Python literal ``float('inf')`` that pracmln files carry)."""
    toks: list[tuple[str, str]] = []
    pos = 0
    stripped = text.rstrip()
    while pos < len(stripped):
        m = _EXPR_TOKEN.match(stripped, pos)
        if m is None:
            raise _ExprError(text)
        num, name, op, single, double = m.groups()
        if num:
            toks.append(("num", num))
        elif name:
            toks.append(("name", name))
        elif op:
            toks.append(("op", op))
        else:
            toks.append(("str", single if single is not None else double))
        pos = m.end()
    toks.append(("end", ""))
    i = 0

    def peek() -> tuple[str, str]:
        return toks[i]

    def eat(op: str) -> bool:
        nonlocal i
        if toks[i] == ("op", op):
            i += 1
            return True
        return False

    def expr() -> float:
        value = term()
        while True:
            if eat("+"):
                value += term()
            elif eat("-"):
                value -= term()
            else:
                return value

    def term() -> float:
        value = unary()
        while True:
            if eat("*"):
                value *= unary()
            elif eat("/"):
                value /= unary()
            else:
                return value

    def unary() -> float:
        if eat("-"):
            return -unary()
        if eat("+"):
            return unary()
        return power()

    def power() -> float:
        base = primary()
        if eat("**") or eat("^"):
            return float(base ** unary())
        return base

    def primary() -> float:
        nonlocal i
        kind, tok = peek()
        if kind == "num":
            i += 1
            return float(tok)
        if eat("("):
            value = expr()
            if not eat(")"):
                raise _ExprError(text)
            return value
        if kind == "name" and tok == "float" and toks[i + 1] == ("op", "("):
            i += 2
            inner_kind, inner = peek()
            if inner_kind == "str":
                if not _FLOAT_TEXT.fullmatch(inner):
                    raise _ExprError(text)
                i += 1
                value = float(inner)
            else:
                value = expr()
            if not eat(")"):
                raise _ExprError(text)
            return value
        if kind == "name":
            i += 1
            if eat("("):
                fn = _FUNCS.get(tok)
                if fn is None:
                    raise _ExprError(text)
                args = [expr()]
                while eat(","):
                    args.append(expr())
                if not eat(")"):
                    raise _ExprError(text)
                return float(fn(*args))
            if tok in _NAMES:
                return _NAMES[tok]
        raise _ExprError(text)

    try:
        value = expr()
    except (ArithmeticError, ValueError, TypeError) as exc:
        raise _ExprError(text) from exc
    if peek()[0] != "end" or math.isnan(value):
        raise _ExprError(text)
    return value


def _try_weight(token: str) -> float | None:
    try:
        return parse_weight(token)
    except _ExprError:
        return None


_INFINITE = re.compile(r"[-+]?(inf|infinity|float\((['\"])[-+]?(inf|infinity)\2\))", re.I)
#: A token that reads as a number: digits, or a function of numbers (``log(0)``), or nan.
_WEIGHT_LIKE = re.compile(
    rf"[-+]?(\d|\.\d|nan\b|float\(|(?:{'|'.join(_FUNCS)})\([\d.eE+\-*/(), ]*\)$)", re.I
)


def _line_weight(token: str, source: str, line: int) -> float | None:
    """The weight a formula line starts with, None if it starts with the formula itself.

    A token that reads as a number but is not a finite one (``1e999``, ``log(0)``, ``1/0``,
    ``nan``) is a bad weight, not part of a formula; ``inf`` (or ``-inf``) is written out."""
    value = _try_weight(token)
    if value is not None and (math.isfinite(value) or _INFINITE.fullmatch(token)):
        return value
    if value is not None or _WEIGHT_LIKE.match(token):
        raise MLNSyntaxError(
            source,
            line,
            1,
            "a finite weight (a number or an expression such as log(0.5); inf for a hard formula)",
            token,
        )
    return None


# -- conjunctions of literals ------------------------------------------------------------------

#: One literal of a plain conjunction: ``pred(a,b)`` or ``!pred(a,b)`` with word-character
#: arguments (``?x`` variables in PRACGrammar).
_PLAIN_LITERAL = {
    "PRAC": r"!?\s*\w+\s*\(\s*\??\w+(?:\s*,\s*\??\w+)*\s*\)",
    "Standard": r"!?\s*\w+\s*\(\s*\w+(?:\s*,\s*\w+)*\s*\)",
}
_PLAIN_CONJUNCTION = {
    grammar: re.compile(rf"{literal}(?:\s*\^\s*{literal})*", re.ASCII)
    for grammar, literal in _PLAIN_LITERAL.items()
}
_QUANTIFIERS = ("EXIST", "EXISTS")


class _PlainConjunctions:
    """Parser of the most common formula shape, a conjunction of literals over plain arguments
    (``a(x,B) ^ !b(x)``), with the atoms of one file shared; :meth:`parse` gives what
    :class:`_Parser` gives, or None for any other text."""

    def __init__(self, grammar: str) -> None:
        self.grammar = grammar
        self.pattern = _PLAIN_CONJUNCTION[grammar]
        self.atoms: dict[str, Atom] = {}

    def term(self, text: str) -> Term:
        if self.grammar == "PRAC":
            return Var(text[1:]) if text.startswith("?") else Const(text)
        return Var(text) if text[0].islower() else Const(text)

    def atom(self, text: str) -> Atom | None:
        atom = self.atoms.get(text)
        if atom is None:
            name, _, args = text.partition("(")
            name = name.strip()
            if name in _QUANTIFIERS:
                return None
            terms = tuple(self.term(a.strip()) for a in args.rstrip()[:-1].split(","))
            atom = self.atoms[text] = Atom(name, terms)
        return atom

    def parse(self, text: str) -> tuple[Node, list[Atom]] | None:
        if not self.pattern.fullmatch(text):
            return None
        literals: list[Node] = []
        atoms: list[Atom] = []
        for part in text.split("^"):
            part = part.strip()
            negated = part.startswith("!")
            atom = self.atom(part[1:].lstrip() if negated else part)
            if atom is None:
                return None
            atoms.append(atom)
            literals.append(Not(atom) if negated else atom)
        return (literals[0] if len(literals) == 1 else And(tuple(literals))), atoms


# -- files -----------------------------------------------------------------------------------

_BLOCK_COMMENT = re.compile(r"/\*.*?\*/", re.S)
_DOMAIN_DECL = re.compile(r"^([A-Za-z_][\w\-']*)\s*=\s*\{(.*)\}\s*$")
_PRED_DECL = re.compile(r"^([A-Za-z_][\w\-']*)\s*\(([^()]*)\)\s*$")
_DECL_ARG = re.compile(r"^([A-Za-z_][\w\-']*)\s*([!?]?)$")
_CONSTS = {
    name: re.compile(rf"^(?:{ident}|\"[^\"\n]*\")$")
    for name, ident in (("PRAC", _PRAC_IDENT), ("Standard", _IDENT))
}
_UNIQUE = re.compile(r"^#unique\s*\{(.*)\}\s*$")
_VARIABLE_DEFINITION = re.compile(r"^\$\w+\s*=(?![>/])")
_PROBABILITY_CONSTRAINT = re.compile(r"^(?:P|R|SE)\(.*\)\s*=\s*[\d.eE+\-]+$")


def _lines(text: str) -> list[tuple[int, str]]:
    """Comment-free, stripped, non-empty lines with their 1-based numbers."""
    text = _BLOCK_COMMENT.sub(lambda m: "\n" * m.group().count("\n"), text.replace("\r", ""))
    out = []
    for number, raw in enumerate(text.split("\n"), start=1):
        line = raw.split("//", 1)[0].strip()
        if line:
            out.append((number, line))
    return out


def _split_first(line: str) -> tuple[str, str]:
    parts = line.split(None, 1)
    return parts[0], (parts[1] if len(parts) > 1 else "")


def _domain_values(body: str, grammar: str, source: str, line: int) -> list[str]:
    values = [v.strip() for v in body.split(",")] if body.strip() else []
    for v in values:
        if not _CONSTS[grammar].match(v):
            raise MLNSyntaxError(source, line, 1, "a comma-separated list of constants", v)
    return values


def _predicate_decl(line: str, source: str, number: int) -> Predicate | None:
    m = _PRED_DECL.match(line)
    if m is None:
        return None
    domains: list[str] = []
    functional: int | None = None
    soft = False
    for i, arg in enumerate(a.strip() for a in m.group(2).split(",")):
        am = _DECL_ARG.match(arg)
        if am is None:
            return None
        domains.append(am.group(1))
        if am.group(2):
            if functional is not None:
                raise MLNSyntaxError(
                    source, number, 1, "at most one functional ('!'/'?') argument", arg
                )
            functional, soft = i, am.group(2) == "?"
    return Predicate(m.group(1), tuple(domains), functional, soft)


@dataclass
class ParsedMLN:
    predicates: list[Predicate] = field(default_factory=list)
    domains: dict[str, list[str]] = field(default_factory=dict)
    formulas: list[Formula] = field(default_factory=list)
    formula_lines: list[tuple[str, int]] = field(default_factory=list)


def parse_mln_text(
    text: str, grammar: str = "PRAC", source: str = "<string>", into: ParsedMLN | None = None
) -> ParsedMLN:
    """Parse ``.mln`` text (declarations, directives, weighted formulas) into a :class:`ParsedMLN`.

    A formula line without a weight and without a trailing ``.`` gets weight 0 (the authors'
    ``formula.txt`` is written that way); ``inf`` weights and a trailing ``.`` mark hard formulas.
    """
    grammar = normalise_grammar(grammar)
    out = into if into is not None else ParsedMLN()
    declared = {p.name: p for p in out.predicates}
    fixweight = False
    fuzzy_line: int | None = None
    unique: tuple[str, ...] = ()
    plain = _PlainConjunctions(grammar)
    weights: dict[str, float | None] = {}
    for number, line in _lines(text):
        if line.startswith("#"):
            um = _UNIQUE.match(line)
            if um is not None:
                names = [n.strip() for n in um.group(1).split(",") if n.strip()]
                prefix = "+?" if grammar == "PRAC" else "+"
                if not names or any(
                    not n.startswith(prefix) or len(n) == len(prefix) for n in names
                ):
                    raise MLNSyntaxError(
                        source, number, 1, f"#unique{{{prefix}a,{prefix}b,...}}", line
                    )
                unique = tuple(n[len(prefix) :] for n in names)
            elif line == "#fixweight":
                fixweight = True
            elif line == "#fuzzy":
                warnings.warn(
                    f"{source}:{number}: #fuzzy: fuzzy logic is not supported; the next "
                    "predicate is treated as binary (as pracmln does with FirstOrderLogic)",
                    MLNWarning,
                    stacklevel=2,
                )
                fuzzy_line = number
            else:
                raise MLNSyntaxError(
                    source, number, 1, "#unique{...}, #fixweight or #fuzzy", line.split()[0]
                )
            continue
        if _PROBABILITY_CONSTRAINT.match(line):
            raise MLNSyntaxError(
                source,
                number,
                1,
                "a formula or declaration: probability constraints (pracmln's P(f) = p, "
                "R(f) = p, SE(f) = p) are not supported; remove the line or state the belief "
                "as a weighted formula",
                line,
            )
        if _VARIABLE_DEFINITION.match(line):
            raise MLNSyntaxError(
                source,
                number,
                1,
                "a formula or declaration: pracmln's variable definitions ($name = ...) are not "
                "supported",
                line,
            )
        decl = _predicate_decl(line, source, number)
        if fuzzy_line is not None and decl is None:
            raise MLNSyntaxError(
                source, number, 1, f"a predicate declaration after #fuzzy (line {fuzzy_line})", line
            )
        dm = _DOMAIN_DECL.match(line)
        if dm is not None:
            values = out.domains.setdefault(dm.group(1), [])
            values.extend(
                v for v in _domain_values(dm.group(2), grammar, source, number) if v not in values
            )
            continue
        first, rest = _split_first(line)
        weight = None
        if rest.strip() and decl is None:
            if first not in weights:
                weights[first] = _line_weight(first, source, number)
            weight = weights[first]
        if weight is None:
            if decl is not None and (decl.name not in declared or declared[decl.name] == decl):
                if decl.name not in declared:
                    declared[decl.name] = decl
                    out.predicates.append(decl)
                fuzzy_line = None
                continue
            body_text, col0 = line, 1
        else:
            body_text, col0 = rest.strip(), len(line) - len(rest.strip()) + 1
        # As in pracmln, a final '.' marks a hard formula before the formula is read, so a
        # PRACGrammar constant may end a formula (``p(?x) ^ ?x = A.``).
        hard = body_text.endswith(".")
        if hard and weight is not None:
            raise MLNSyntaxError(
                source,
                number,
                col0 + len(body_text) - 1,
                "a weight or a trailing '.', not both",
                ".",
            )
        if hard:
            body_text = body_text[:-1].rstrip()
        simple = plain.parse(body_text)
        if simple is None:
            parser = _Parser(body_text, grammar, source, number, col0)
            body = parser.formula()
            if parser.peek().kind != "end":
                raise parser.fail("a connective or end of line")
            atoms = list(atoms_of(body))
        else:
            body, atoms = simple
        value = math.inf if hard else (weight if weight is not None else 0.0)
        if value == -math.inf:
            body, value = Not(body), math.inf
        for a in atoms:
            decl_a = declared.get(a.pred)
            if decl_a is None:
                raise MLNSyntaxError(source, number, 1, "a declared predicate", a.pred)
            if len(decl_a.domains) != len(a.args):
                raise MLNSyntaxError(
                    source,
                    number,
                    1,
                    f"{len(decl_a.domains)} arguments for {a.pred}",
                    str(len(a.args)),
                )
        out.formulas.append(Formula(body, value, fixweight, unique))
        out.formula_lines.append((source, number))
        fixweight, unique = False, ()
    return out


@dataclass
class ParsedDatabase:
    """One world of a ``.db`` file: ``(pred, args, truth, line)`` and domains; ``world`` is its
    1-based position among the file's ``---``-separated sections."""

    source: str
    world: int = 1
    atoms: list[tuple[str, tuple[str, ...], float, int]] = field(default_factory=list)
    domains: dict[str, list[str]] = field(default_factory=dict)


def parse_databases_text(
    text: str, grammar: str = "PRAC", source: str = "<string>"
) -> list[ParsedDatabase]:
    """Parse ``.db`` text: ``atom``, ``!atom``, ``0.7 atom`` lines, domain declarations, ``---``
    separators."""
    grammar = normalise_grammar(grammar)
    dbs = [ParsedDatabase(source)]
    for number, line in _lines(text):
        if re.fullmatch(r"-{3,}", line):
            dbs.append(ParsedDatabase(source, len(dbs) + 1))
            continue
        db = dbs[-1]
        dm = _DOMAIN_DECL.match(line)
        if dm is not None:
            values = db.domains.setdefault(dm.group(1), [])
            values.extend(
                v for v in _domain_values(dm.group(2), grammar, source, number) if v not in values
            )
            continue
        first, rest = _split_first(line)
        truth = _try_weight(first) if rest.strip() else None
        body, col0 = (
            (line, 1) if truth is None else (rest.strip(), len(line) - len(rest.strip()) + 1)
        )
        if truth is not None and not 0.0 <= truth <= 1.0:
            raise MLNSyntaxError(source, number, 1, "a soft-evidence probability in [0, 1]", first)
        parser = _Parser(body, grammar, source, number, col0)
        negated = parser.peek().kind == "bang"
        if negated:
            parser.i += 1
        atom = parser.atom(True)
        if parser.peek().kind != "end":
            raise parser.fail("end of line after a ground atom")
        value = 1.0 if truth is None else truth
        args = tuple(a.name for a in atom.args if isinstance(a, Const))
        db.atoms.append((atom.pred, args, 1.0 - value if negated else value, number))
    return [db for db in dbs if db.atoms or db.domains] or [ParsedDatabase(source)]
