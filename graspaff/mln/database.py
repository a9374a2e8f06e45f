"""Evidence databases (``.db`` files): true, false and soft-evidence ground atoms, several worlds
per file."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from .errors import MLNError, MLNEvidenceError, read_source
from .model import MLN
from .syntax import parse_databases_text, parse_formula

__all__ = [
    "Database",
    "GroundAtom",
    "atom_name",
    "parse_ground_atom",
    "read_databases",
    "write_databases",
]

GroundAtom = tuple[str, tuple[str, ...]]


def atom_name(atom: GroundAtom) -> str:
    """``("p", ("a", "b"))`` → ``"p(a,b)"`` (the ``.db`` spelling)."""
    return f"{atom[0]}({','.join(atom[1])})"


def parse_ground_atom(text: str, grammar: str = "PRAC") -> GroundAtom:
    """Parse ``"p(a,b)"`` into a :data:`GroundAtom`."""
    from .logic import Atom, Const

    node = parse_formula(text, grammar)
    if not isinstance(node, Atom) or not all(isinstance(a, Const) for a in node.args):
        raise MLNError(f"not a ground atom: {text!r}")
    return node.pred, tuple(a.name for a in node.args if isinstance(a, Const))


@dataclass
class Database:
    """One evidence world: ground atom → truth (1.0 true, 0.0 false, in between = soft evidence).

    ``source`` and ``world`` say where it was read (file, 1-based world in that file), for
    messages; they take no part in comparisons."""

    evidence: dict[GroundAtom, float] = field(default_factory=dict)
    domains: dict[str, list[str]] = field(default_factory=dict)
    source: str = field(default="", compare=False)
    world: int = field(default=0, compare=False)

    @property
    def label(self) -> str:
        """``"train.db, world 3"``, or ``"world 3"`` / ``""`` when not read from a file."""
        where = f"world {self.world}" if self.world else ""
        return ", ".join(part for part in (self.source, where) if part)

    @classmethod
    def from_atoms(
        cls, atoms: Mapping[str, float] | Iterable[str], grammar: str = "PRAC"
    ) -> Database:
        """Build from ``{"p(a)": 1.0, ...}`` or ``.db``-style lines (``"p(a)"``, ``"!p(a)"``, ``"0.7
        p(a)"``)."""
        db = cls()
        items = atoms.items() if isinstance(atoms, Mapping) else ((a, 1.0) for a in atoms)
        for text, value in items:
            text = text.strip()
            head, _, rest = text.partition(" ")
            if rest.strip():
                try:
                    text, value = rest.strip(), float(head) * value
                except ValueError as exc:
                    raise MLNError(f"not a ground atom: {text!r}") from exc
            if text.startswith("!"):
                text, value = text[1:], 1.0 - value
            db.evidence[parse_ground_atom(text, grammar)] = float(value)
        return db

    def truth(self, atom: GroundAtom | str) -> float | None:
        key = parse_ground_atom(atom) if isinstance(atom, str) else atom
        return self.evidence.get(key)

    def without(self, predicates: Iterable[str]) -> Database:
        """Copy without the atoms of the given predicates (e.g. drop the answers from a query
        world)."""
        drop = set(predicates)
        return Database(
            {k: v for k, v in self.evidence.items() if k[0] not in drop},
            dict(self.domains),
            self.source,
            self.world,
        )

    def to_text(self) -> str:
        lines = [f"{k} = {{{', '.join(v)}}}" for k, v in self.domains.items()]
        for atom, value in self.evidence.items():
            name = atom_name(atom)
            lines.append(
                name if value == 1.0 else f"!{name}" if value == 0.0 else f"{value!r} {name}"
            )
        return "\n".join(lines) + "\n"

    def __len__(self) -> int:
        return len(self.evidence)


def read_databases(
    source: str | Path,
    mln: MLN,
    grammar: str | None = None,
    closed_domains: Mapping[str, Sequence[str]] | None = None,
) -> list[Database]:
    """Read ``.db`` worlds from a path or from text; validates predicates and arities against
    ``mln``, and, for each domain in ``closed_domains``, that every constant is one of its
    values (a misspelt ``hasShape(x,cylindr)`` in query evidence)."""
    if isinstance(source, Path) or ("\n" not in source and Path(source).is_file()):
        name = str(source)
        text = read_source(source)
    else:
        name, text = "<string>", source
    out = []
    for raw in parse_databases_text(text, grammar or mln.grammar, name):
        db = Database(
            domains={k: list(v) for k, v in raw.domains.items()}, source=name, world=raw.world
        )
        for pred, args, value, line in raw.atoms:
            decl = mln.predicates.get(pred)
            if decl is None:
                raise MLNEvidenceError(
                    f"{name}:{line}: unknown predicate {pred!r} "
                    f"(declared: {', '.join(mln.predicates)})"
                )
            if len(decl.domains) != len(args):
                raise MLNEvidenceError(
                    f"{name}:{line}: {pred} takes {len(decl.domains)} arguments, got {len(args)}"
                )
            for arg, dom in zip(args, decl.domains, strict=True):
                values = (closed_domains or {}).get(dom)
                if values is not None and arg not in values:
                    raise MLNEvidenceError(
                        f"{name}:{line}: {pred}: constant {arg!r} is not in domain {dom} "
                        f"({', '.join(values)})"
                    )
            key = (pred, args)
            if key in db.evidence and db.evidence[key] != value:
                raise MLNEvidenceError(
                    f"{name}:{line}: conflicting truth values for {atom_name(key)}"
                )
            db.evidence[key] = value
        out.append(db)
    return out


def write_databases(databases: Sequence[Database], path: str | Path) -> None:
    Path(path).write_text("---\n".join(db.to_text() for db in databases), encoding="utf-8")
