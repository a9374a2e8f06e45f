"""Knowledge-base worlds: read and write the pracmln world format, import datasets, and pick
the worlds a run learns from (an imported dataset, a folder, or the embedded catalogue)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from graspaff.catalogue import load_catalogue
from graspaff.data.store import (
    DATASET_FILES,
    check_name,
    data_home,
    import_dataset,
    stored_dataset,
    verify_folder,
)
from graspaff.data.worlds import (
    ATTRIBUTE_OF,
    PREDICATES,
    DatasetError,
    format_worlds,
    parse_worlds,
    read_text,
    read_worlds,
)
from graspaff.files import write_atomic
from graspaff.types import World

__all__ = [
    "ATTRIBUTE_OF",
    "DATASET_FILES",
    "PREDICATES",
    "DatasetError",
    "check_name",
    "data_home",
    "embedded_worlds",
    "format_worlds",
    "import_dataset",
    "parse_worlds",
    "read_text",
    "read_worlds",
    "resolve_worlds",
    "split_by_signature",
    "stored_dataset",
    "uses_embedded",
    "verify_folder",
    "write_atomic",
]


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
    return name == "embedded" or (name == "auto" and stored_dataset("ardon2019") is None)


def read_dataset_path(path: str | Path) -> list[World]:
    """The worlds of ``dataset.path``: a pracmln worlds file, or a dataset folder (its
    ``data.txt``, checked against its ``SHA256SUMS`` when it has one)."""
    p = Path(path).expanduser()
    if not p.exists():
        raise DatasetError(f"{p}: no such file or folder; expected pracmln worlds or a dataset")
    if p.is_dir():
        if not (p / "data.txt").is_file():
            raise DatasetError(
                f"{p}: a folder without data.txt; expected the authors' dataset layout "
                f"({', '.join(DATASET_FILES)})"
            )
        if (p / "SHA256SUMS").exists():
            verify_folder(p)
        p = p / "data.txt"
    worlds = read_worlds(p)
    if not worlds:
        raise DatasetError(f"{p}: holds no worlds")
    return worlds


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
        return read_dataset_path(path), str(Path(path).expanduser())
    stored_name = "ardon2019" if name == "auto" else name
    stored = stored_dataset(stored_name)
    if stored is None:
        raise DatasetError(
            f"dataset {stored_name!r} is not imported (looked in {data_home() / 'datasets'}); "
            "run `graspaff-data import PATH`"
        )
    return read_worlds(stored / "data.txt"), str(stored)


def split_by_signature(
    worlds: Sequence[World], test_fraction: float, seed: int
) -> tuple[list[int], list[int]]:
    """Indices of a train/test split where no test object signature (shape, material,
    texture, category) appears in training: ``test_fraction`` of the distinct signatures go to
    the test side.  The split is scikit-learn's ``GroupShuffleSplit(test_size=test_fraction,
    random_state=seed)`` over the signatures, so other tools can reproduce it exactly."""
    groups = ["|".join(w.signature()) for w in worlds]
    from sklearn.model_selection import GroupShuffleSplit

    splitter = GroupShuffleSplit(n_splits=1, test_size=test_fraction, random_state=seed)
    train, test = next(splitter.split(np.zeros(len(worlds)), groups=groups))
    return sorted(int(i) for i in train), sorted(int(i) for i in test)
