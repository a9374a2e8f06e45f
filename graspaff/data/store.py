"""The data home: datasets stored by ``graspaff-data import``, checked against their checksums
when they are imported and again before they are used.

A dataset lives in ``DATA_HOME/datasets/NAME/``: the authors' files and the ``SHA256SUMS``
that covers each of them.  An import checks everything in memory first, writes a new folder
beside the old one and swaps it in by renames, so a failed or interrupted import leaves the
stored dataset as it was; nothing outside ``datasets/NAME`` (and its own hidden staging
folders beside it) is ever written or removed.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import stat
import tempfile
import urllib.request
from pathlib import Path

from graspaff.data.worlds import DatasetError, parse_worlds
from graspaff.files import umask

#: The authors' files, as ``graspaff-data import`` expects them; its ``SHA256SUMS`` must
#: cover every one.
DATASET_FILES = (
    "data.txt",
    "predicate.txt",
    "formula.txt",
    "learnt_mln.mln",
    "inference_data.txt",
    "query.txt",
)
#: A dataset's name: a plain identifier, so that it names one folder of the data home.
DATASET_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_-]{0,63}")
#: The largest file an import reads.
MAX_FILE_BYTES = 256 * 2**20
_DIGEST = re.compile(r"[0-9a-f]{64}")
_FILE_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*")
_URL = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*://")

#: Files already checked in this process, by path: (size, mtime_ns, digest).
_checked: dict[Path, tuple[int, int, str]] = {}


def data_home() -> Path:
    """Where imported datasets live: ``$GRASPAFF_DATA`` or ``$XDG_DATA_HOME/graspaff``."""
    if env := os.environ.get("GRASPAFF_DATA"):
        return Path(env)
    base = os.environ.get("XDG_DATA_HOME") or Path.home() / ".local" / "share"
    return Path(base) / "graspaff"


def check_name(name: str) -> str:
    """``name`` if it is a valid dataset name, else a :class:`DatasetError` saying what is."""
    if not DATASET_NAME.fullmatch(name):
        raise DatasetError(
            f"dataset name {name!r} is not a plain identifier: expected a letter, then up to 63 "
            "letters, digits, '_' or '-'"
        )
    return name


def parse_checksums(text: str, source: str) -> dict[str, str]:
    """A ``SHA256SUMS`` file (``sha256sum``'s output) as {file name: digest}.

    Every entry must name a plain file of the same folder (no ``/``, no ``..``), once."""
    sums: dict[str, str] = {}
    for line_no, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        parts = line.split()
        if len(parts) != 2 or not _DIGEST.fullmatch(parts[0]):
            raise DatasetError(f"{source}:{line_no}: expected '<sha256> <file>', got {line!r}")
        fname = parts[1].removeprefix("*")
        if not _FILE_NAME.fullmatch(fname):
            raise DatasetError(
                f"{source}:{line_no}: {fname!r} is not a file of this folder; entries name "
                "plain files beside SHA256SUMS (no '/', no '..')"
            )
        if fname in sums:
            raise DatasetError(f"{source}:{line_no}: {fname} is listed twice")
        sums[fname] = parts[0]
    missing = [f for f in DATASET_FILES if f not in sums]
    if missing:
        raise DatasetError(
            f"{source}: leaves out {', '.join(missing)}; it must cover every file of the "
            f"dataset ({', '.join(DATASET_FILES)})"
        )
    return sums


def _read_source(source: str, fname: str) -> bytes:
    """One file of an import's source folder or URL, read whole (at most MAX_FILE_BYTES)."""
    where = f"{source.rstrip('/')}/{fname}"
    if _URL.match(source):
        try:
            with urllib.request.urlopen(where, timeout=30) as response:
                data: bytes = response.read(MAX_FILE_BYTES + 1)
        except (OSError, ValueError) as exc:
            raise DatasetError(f"{where}: cannot fetch ({exc})") from None
    else:
        path = Path(source).expanduser() / fname
        try:
            info = path.stat()
        except OSError:
            raise DatasetError(f"{path}: missing from the dataset folder") from None
        if not stat.S_ISREG(info.st_mode):
            raise DatasetError(f"{path}: not a regular file")
        if info.st_size > MAX_FILE_BYTES:
            raise DatasetError(f"{path}: {info.st_size} bytes, over the {MAX_FILE_BYTES} limit")
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise DatasetError(f"{path}: cannot read ({exc.strerror})") from None
    if len(data) > MAX_FILE_BYTES:
        raise DatasetError(f"{where}: over the {MAX_FILE_BYTES}-byte limit")
    return data


def _text(data: bytes, where: str) -> str:
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DatasetError(f"{where}: byte {exc.start} is not UTF-8 text") from None


def _checked_files(source: str) -> dict[str, bytes]:
    """Every file the source's ``SHA256SUMS`` lists, read and checked: digests, UTF-8 text,
    and worlds in ``data.txt``.  Errors name the source's own path."""
    sums_where = f"{source.rstrip('/')}/SHA256SUMS"
    sums = parse_checksums(_text(_read_source(source, "SHA256SUMS"), sums_where), sums_where)
    files = {}
    for fname, digest in sums.items():
        data = _read_source(source, fname)
        where = f"{source.rstrip('/')}/{fname}"
        got = hashlib.sha256(data).hexdigest()
        if got != digest:
            raise DatasetError(
                f"{where}: checksum {got[:12]}… does not match SHA256SUMS {digest[:12]}…"
            )
        text = _text(data, where)
        if fname == "data.txt" and not parse_worlds(text, where):
            raise DatasetError(f"{where}: holds no worlds; a dataset needs at least one")
        files[fname] = data
    return files


def _recover(target: Path) -> None:
    """Before an import: finish a swap that was interrupted (the previous folder goes back if
    the new one never arrived, and is removed if it did) and remove staging folders that a
    killed import left."""
    previous = target.with_name(f".{target.name}.previous")
    if previous.is_dir():
        if target.exists():
            shutil.rmtree(previous)
        else:
            os.rename(previous, target)
    for staging in target.parent.glob(f".{target.name}.staging-*"):
        shutil.rmtree(staging, ignore_errors=True)


def import_dataset(
    source: str | Path, name: str = "ardon2019", *, home: Path | None = None
) -> Path:
    """Store the authors' dataset from a folder (or a URL of one) in the data home as ``name``,
    after checking every file against its ``SHA256SUMS``.  Returns the stored folder."""
    check_name(name)
    files = _checked_files(str(source))
    datasets = (home or data_home()) / "datasets"
    target = datasets / name
    datasets.mkdir(parents=True, exist_ok=True)
    _recover(target)
    staging = Path(tempfile.mkdtemp(dir=datasets, prefix=f".{name}.staging-"))
    try:
        for fname, data in files.items():
            (staging / fname).write_bytes(data)
        sums = "".join(f"{hashlib.sha256(d).hexdigest()}  {f}\n" for f, d in files.items())
        (staging / "SHA256SUMS").write_text(sums)
        os.chmod(staging, 0o777 & ~umask())
        previous = target.with_name(f".{name}.previous")
        if target.exists():
            os.rename(target, previous)
        os.rename(staging, target)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    _recover(target)
    return target


def _digest(path: Path) -> str:
    """The file's sha256, computed once per process while its size and mtime stay the same."""
    info = path.stat()
    seen = _checked.get(path)
    if seen and seen[:2] == (info.st_size, info.st_mtime_ns):
        return seen[2]
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    _checked[path] = (info.st_size, info.st_mtime_ns, digest)
    return digest


def verify_folder(folder: Path) -> None:
    """Check a dataset folder against its own ``SHA256SUMS``: every listed file present and
    unchanged.  A :class:`DatasetError` names the file that is not."""
    sums_path = folder / "SHA256SUMS"
    try:
        text = sums_path.read_text()
    except (OSError, UnicodeDecodeError):
        message = f"{sums_path}: missing or unreadable; import the dataset again"
        raise DatasetError(message) from None
    for fname, digest in parse_checksums(text, str(sums_path)).items():
        path = folder / fname
        if not path.is_file():
            raise DatasetError(f"{path}: missing; import the dataset again")
        got = _digest(path)
        if got != digest:
            raise DatasetError(
                f"{path}: checksum {got[:12]}… does not match its SHA256SUMS {digest[:12]}…: "
                "the file was changed after import; import the dataset again"
            )


def stored_dataset(name: str, home: Path | None = None) -> Path | None:
    """The folder of the imported dataset ``name``, verified, or None if it is not imported.

    Reading never writes: if an import was interrupted mid-swap, the previous folder is read
    (the next import finishes the swap)."""
    target = (home or data_home()) / "datasets" / check_name(name)
    if not target.is_dir():
        target = target.with_name(f".{name}.previous")
        if not target.is_dir():
            return None
    verify_folder(target)
    return target
