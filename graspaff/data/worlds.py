"""The authors' world format: pracmln databases of one object each, with its attributes, the
affordance people named and the grasp region."""

from __future__ import annotations

import re
from collections.abc import Iterable
from pathlib import Path

from graspaff.registry import GraspaffError
from graspaff.types import ATTRIBUTES, World

#: pracmln predicate of each attribute in the authors' data, and of the answer.
PREDICATES: dict[str, str] = {
    "shape": "hasShape",
    "material": "hasMaterial",
    "texture": "hasTexture",
    "category": "isA",
    "location": "canBeFound",
    "affordance": "hasAffordance",
    "region": "graspRegion",
}
ATTRIBUTE_OF = {p: a for a, p in PREDICATES.items()}

_ATOM = re.compile(
    r"^\s*(?P<pred>[A-Za-z_]\w*)\s*\(\s*(?P<obj>[^,()]+?)\s*,\s*(?P<val>[^,()]+?)\s*\)\s*$"
)


class DatasetError(GraspaffError):
    """A dataset file is malformed or missing: the message names the file and line."""


def parse_worlds(text: str, source: str = "<worlds>") -> list[World]:
    """Worlds in the authors' pracmln format: one true atom a line, worlds split by ``---``.

    Every world must give one value of each attribute, one affordance and one region.
    """
    worlds: list[World] = []
    current: dict[str, str] = {}
    start = 1

    def close(line_no: int) -> None:
        nonlocal current
        if not current:
            return
        missing = [a for a in (*ATTRIBUTES, "affordance", "region") if a not in current]
        if missing:
            names = ", ".join(PREDICATES[a] for a in missing)
            raise DatasetError(f"{source}:{start}-{line_no}: world lacks {names}")
        values = {a: current[a] for a in ATTRIBUTES}
        worlds.append(World(values, current["affordance"], current["region"]))
        current = {}

    for line_no, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("//", 1)[0].strip()
        if not line:
            continue
        if line == "---":
            close(line_no)
            start = line_no + 1
            continue
        match = _ATOM.match(line)
        if match is None:
            raise DatasetError(
                f"{source}:{line_no}: expected an atom like hasShape(x,cube), got {line!r}"
            )
        pred, value = match["pred"], match["val"]
        if pred not in ATTRIBUTE_OF:
            raise DatasetError(
                f"{source}:{line_no}: unknown predicate {pred!r}; "
                f"expected one of {sorted(ATTRIBUTE_OF)}"
            )
        attribute = ATTRIBUTE_OF[pred]
        if attribute in current:
            raise DatasetError(f"{source}:{line_no}: second {pred} atom in one world")
        if not current:
            start = line_no
        current[attribute] = value
    close(len(text.splitlines()))
    return worlds


def read_text(path: Path) -> str:
    """A dataset file's text, or a :class:`DatasetError` naming the file: a folder, a file that
    cannot be read, or one that is not UTF-8 text."""
    if path.is_dir():
        raise DatasetError(f"{path}: is a folder; expected a file of pracmln worlds")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise DatasetError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DatasetError(
            f"{path}: byte {exc.start} is not UTF-8 text; expected pracmln worlds"
        ) from None


def read_worlds(path: str | Path) -> list[World]:
    """:func:`parse_worlds` of a file."""
    path = Path(path)
    return parse_worlds(read_text(path), str(path))


def format_worlds(worlds: Iterable[World], obj: str = "x") -> str:
    """Worlds as pracmln databases (the inverse of :func:`parse_worlds`)."""
    blocks = []
    for w in worlds:
        atoms = {**w.values, "affordance": w.affordance, "region": w.region}
        blocks.append("\n".join(f"{PREDICATES[a]}({obj},{v})" for a, v in atoms.items()))
    return "\n---\n".join(blocks) + "\n"
