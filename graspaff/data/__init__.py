"""Knowledge-base worlds: read and write the pracmln world format, import datasets, and pick
the worlds a run learns from (an imported dataset, a folder, or the embedded catalogue)."""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import tempfile
import urllib.request
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np
from sklearn.model_selection import GroupShuffleSplit

from graspaff.catalogue import load_catalogue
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
#: The authors' files, as ``graspaff-data import`` expects them.
DATASET_FILES = (
    "data.txt",
    "predicate.txt",
    "formula.txt",
    "learnt_mln.mln",
    "inference_data.txt",
    "query.txt",
)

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


def read_worlds(path: str | Path) -> list[World]:
    """:func:`parse_worlds` of a file."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise DatasetError(f"{path}: cannot read ({exc.strerror})") from None
    return parse_worlds(text, str(path))


def format_worlds(worlds: Iterable[World], obj: str = "x") -> str:
    """Worlds as pracmln databases (the inverse of :func:`parse_worlds`)."""
    blocks = []
    for w in worlds:
        atoms = {**w.values, "affordance": w.affordance, "region": w.region}
        blocks.append("\n".join(f"{PREDICATES[a]}({obj},{v})" for a, v in atoms.items()))
    return "\n---\n".join(blocks) + "\n"


def write_atomic(path: str | Path, data: str | bytes) -> None:
    """Write ``data`` (text or bytes) to ``path`` through a temporary file in the same folder,
    so a reader (or a resumed run) never sees half a file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data.encode() if isinstance(data, str) else data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def data_home() -> Path:
    """Where imported datasets live: ``$GRASPAFF_DATA`` or ``$XDG_DATA_HOME/graspaff``."""
    if env := os.environ.get("GRASPAFF_DATA"):
        return Path(env)
    base = os.environ.get("XDG_DATA_HOME") or Path.home() / ".local" / "share"
    return Path(base) / "graspaff"


def _checksums(folder: Path) -> dict[str, str]:
    sums = folder / "SHA256SUMS"
    if not sums.exists():
        raise DatasetError(f"{sums}: missing; a dataset folder carries the SHA256SUMS of its files")
    expected = {}
    for line_no, line in enumerate(sums.read_text().splitlines(), start=1):
        parts = line.split()
        if len(parts) != 2 or not re.fullmatch(r"[0-9a-f]{64}", parts[0]):
            raise DatasetError(f"{sums}:{line_no}: expected '<sha256> <file>', got {line!r}")
        expected[parts[1].lstrip("*")] = parts[0]
    return expected


def import_dataset(
    source: str | Path, name: str = "ardon2019", *, home: Path | None = None
) -> Path:
    """Copy the authors' dataset from a folder (or a URL of one) into the data home, after
    checking every file against its ``SHA256SUMS``.  Returns the stored folder."""
    target = (home or data_home()) / "datasets" / name
    with tempfile.TemporaryDirectory() as tmpdir:
        staging = Path(tmpdir)
        src = str(source)
        for fname in ("SHA256SUMS", *DATASET_FILES):
            if re.match(r"^[a-z]+://", src):
                url = src.rstrip("/") + "/" + fname
                try:
                    with urllib.request.urlopen(url, timeout=30) as response:
                        (staging / fname).write_bytes(response.read())
                except OSError as exc:
                    raise DatasetError(f"{url}: cannot fetch ({exc})") from None
            else:
                path = Path(src) / fname
                if not path.exists():
                    raise DatasetError(f"{path}: missing from the dataset folder")
                shutil.copyfile(path, staging / fname)
        for fname, digest in _checksums(staging).items():
            got = hashlib.sha256((staging / fname).read_bytes()).hexdigest()
            if got != digest:
                raise DatasetError(
                    f"{src}/{fname}: checksum {got[:12]}… does not match SHA256SUMS {digest[:12]}…"
                )
        read_worlds(staging / "data.txt")
        target.parent.mkdir(parents=True, exist_ok=True)
        partial = target.with_name(f".{name}.partial")
        shutil.rmtree(partial, ignore_errors=True)
        shutil.copytree(staging, partial)
        if target.exists():
            shutil.rmtree(target)
        os.replace(partial, target)
    return target


def embedded_worlds(
    n: int, seed: int, noise: float, classes: Sequence[str] | None = None
) -> list[World]:
    """The project's own default worlds: generated from the embedded catalogue (from
    ``classes`` only, when given)."""
    return load_catalogue().generate_worlds(
        n, np.random.default_rng(seed), noise=noise, classes=classes
    )


def uses_embedded(name: str = "auto", path: str | None = None) -> bool:
    """Whether :func:`resolve_worlds` with this ``name`` and ``path`` gives embedded worlds."""
    if path:
        return False
    imported = data_home() / "datasets" / "ardon2019" / "data.txt"
    return name == "embedded" or (name == "auto" and not imported.exists())


def resolve_worlds(
    name: str = "auto",
    path: str | None = None,
    *,
    n_worlds: int = 1000,
    seed: int = 0,
    noise: float = 0.1,
    classes: Sequence[str] | None = None,
) -> tuple[list[World], str]:
    """The worlds a run learns from and a description of where they came from.  ``classes``
    restricts embedded worlds to those catalogue classes (datasets have no class identity)."""
    if uses_embedded(name, path):
        return embedded_worlds(n_worlds, seed, noise, classes), f"embedded catalogue, seed {seed}"
    if path:
        p = Path(path).expanduser()
        file = p / "data.txt" if p.is_dir() else p
        return read_worlds(file), str(file)
    imported = data_home() / "datasets" / ("ardon2019" if name == "auto" else name)
    if not (imported / "data.txt").exists():
        raise DatasetError(
            f"dataset {name!r} is not imported (looked in {imported}); "
            "run `graspaff-data import PATH`"
        )
    return read_worlds(imported / "data.txt"), str(imported)


def split_by_signature(
    worlds: Sequence[World], test_fraction: float, seed: int
) -> tuple[list[int], list[int]]:
    """Indices of a train/test split where no test object signature (shape, material,
    texture, category) appears in training: ``test_fraction`` of the distinct signatures go to
    the test side.  The split is scikit-learn's ``GroupShuffleSplit(test_size=test_fraction,
    random_state=seed)`` over the signatures, so other tools can reproduce it exactly."""
    groups = ["|".join(w.signature()) for w in worlds]
    splitter = GroupShuffleSplit(n_splits=1, test_size=test_fraction, random_state=seed)
    train, test = next(splitter.split(np.zeros(len(worlds)), groups=groups))
    return sorted(int(i) for i in train), sorted(int(i) for i in test)
