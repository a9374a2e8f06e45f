"""Error types of the MLN engine; all engine failures derive from :class:`MLNError`."""

from __future__ import annotations


class MLNError(Exception):
    """Base class of all errors raised by :mod:`graspaff.mln`."""


class MLNSyntaxError(MLNError):
    """Malformed ``.mln``/``.db`` text: names the source, line, column and what was expected."""

    def __init__(
        self, source: str, line: int, column: int, expected: str, found: str | None = None
    ) -> None:
        self.source = source
        self.line = line
        self.column = column
        self.expected = expected
        self.found = found
        where = f"{source}:{line}:{column}"
        tail = f", found {found!r}" if found is not None else ""
        super().__init__(f"{where}: expected {expected}{tail}")


class MLNWarning(UserWarning):
    """A file feature read in a weaker sense than pracmln's (e.g. ``#fuzzy`` read as binary)."""


class MLNEvidenceError(MLNError):
    """Evidence that does not fit the model (unknown predicate/constant, broken functional
    constraint)."""


class MLNInferenceError(MLNError):
    """Inference that cannot be carried out (contradictory evidence, too large for exact)."""


def read_source(path: object) -> str:
    """A ``.mln`` or ``.db`` file's text, or an :class:`MLNError` naming the file: one that
    cannot be read, or one that is not UTF-8 text (with the offending byte)."""
    from pathlib import Path

    try:
        data = Path(str(path)).read_bytes()
    except OSError as exc:
        raise MLNError(f"cannot read {path}: {exc.strerror}") from exc
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise MLNError(
            f"{path}: byte {exc.start} (0x{data[exc.start]:02x}) is not UTF-8; "
            "expected UTF-8 text in pracmln's format"
        ) from None
