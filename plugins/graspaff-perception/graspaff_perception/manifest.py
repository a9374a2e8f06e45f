"""Model manifests: what a folder of model files holds, how it was made, and their checksums.

``MANIFEST.json`` beside the model files::

    {"format": 1,
     "files": {"cnn.pt": {"sha256": "...", "bytes": 1774071, "input": "...",
                          "command": "graspaff task=train_perception ..."}, ...}}

:func:`check_model_file` is called before a model file is read: a file the manifest lists
must have the listed checksum (a changed or truncated file is refused, naming it); a folder
without a manifest (a model someone trained and saved elsewhere) is read as it is.  Files are
hashed once a process (keyed on size and modification time).  ``task=train_perception``
writes the manifest of the folder it writes into.
"""

from __future__ import annotations

import functools
import hashlib
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from graspaff.files import write_atomic
from graspaff.registry import GraspaffError

MANIFEST = "MANIFEST.json"
FORMAT = 1
#: the model files a folder can hold, and the input each takes
MODEL_FILES: Mapping[str, str] = {
    "cnn.pt": "RGB crop 64 x 64 of the target and the scene at 48 x 36 (torch state_dict)",
    "cnn.json": "the CNN's model card: classes, input sizes, training data and accuracy",
    "regions_svm.npz": "patch features of regionsFromCloud's decomposition (RBF SVM)",
    "regions_refine.npz": "per-point features and the patch SVM's scores (perceptron ensemble)",
    "regions_context.npz": "the refiner's inputs, distances and context features (trees)",
}


class ModelFileError(GraspaffError):
    """A model file does not match its folder's manifest, or the manifest is unreadable."""


@functools.cache
def _sha256(path: Path, size: int, mtime_ns: int) -> str:
    del size, mtime_ns  # the cache key: a rewritten file is hashed again
    digest = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def sha256(path: Path) -> str:
    st = path.stat()
    return _sha256(path.resolve(), st.st_size, st.st_mtime_ns)


def read_manifest(folder: Path) -> dict[str, Any] | None:
    """``folder``'s manifest, or None when it has none."""
    path = folder / MANIFEST
    if not path.is_file():
        return None
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ModelFileError(f"{path}: not a readable manifest ({exc})") from None
    if (
        not isinstance(doc, dict)
        or doc.get("format") != FORMAT
        or not isinstance(doc.get("files"), dict)
    ):
        raise ModelFileError(f"{path}: expected {{'format': {FORMAT}, 'files': {{...}}}}")
    return doc


def check_model_file(path: Path) -> None:
    """Refuse ``path`` if its folder's manifest lists it with another checksum."""
    doc = read_manifest(path.parent)
    if doc is None:
        return
    entry = doc["files"].get(path.name)
    if entry is None:
        return
    found = sha256(path)
    if found != entry.get("sha256"):
        raise ModelFileError(
            f"{path}: sha256 {found[:12]}… does not match {path.parent / MANIFEST} "
            f"({str(entry.get('sha256'))[:12]}…); the file changed since `{entry.get('command')}` "
            "wrote it"
        )


def write_manifest(folder: Path, command: str, written: set[str]) -> Path:
    """The manifest of the model files in ``folder`` (written atomically): the files in
    ``written`` were made by ``command``; the others keep the command their entry names when
    their checksum still matches it."""
    old = read_manifest(folder) or {"files": {}}
    files: dict[str, dict[str, Any]] = {}
    for name, what in MODEL_FILES.items():
        path = folder / name
        if not path.is_file():
            continue
        digest = sha256(path)
        before = old["files"].get(name, {})
        made_by = command if name in written else before.get("command", "")
        if name not in written and before.get("sha256") != digest:
            made_by = ""
        files[name] = {
            "sha256": digest,
            "bytes": path.stat().st_size,
            "input": what,
            "command": made_by or "unknown",
        }
    doc = {"format": FORMAT, "files": files}
    path = folder / MANIFEST
    write_atomic(path, json.dumps(doc, indent=1) + "\n")
    return path
