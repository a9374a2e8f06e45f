"""Markdown tables for the docs: benchmark figures and the settings reference."""

from __future__ import annotations

import datetime
import os
import platform
from collections.abc import Iterable, Sequence


def cell(value: object) -> str:
    """One table cell: ``|`` escaped, line breaks as spaces."""
    return str(value).replace("|", "\\|").replace("\n", " ")


def markdown_table(header: Sequence[str], rows: Iterable[Sequence[object]]) -> str:
    """A GitHub-flavoured markdown table."""
    lines = [
        "| " + " | ".join(cell(h) for h in header) + " |",
        "|" + "---|" * len(header),
    ]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


def measured_on() -> str:
    """Today's date (UTC) and this machine, for the line above a benchmark's table."""
    today = datetime.datetime.now(datetime.UTC).date().isoformat()
    cores = os.cpu_count() or 0
    return (
        f"measured {today} on a {cores}-core {platform.machine()} {platform.system()} machine,"
        f" Python {platform.python_version()}"
    )
