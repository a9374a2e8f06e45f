"""The settings reference in ``docs/configs.md``: every field of the root schema and of each
registered implementation's config dataclass, with its type, default and meaning.

The meaning is the comment beside (or just above) the field in the dataclass's source.  Run

    python -m graspaff.settings_table [--write docs/configs.md]

to print the tables, or to rewrite them between the markers in that file;
``tests/test_settings_table.py`` fails when the committed tables differ from these.
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import re
import sys
from collections.abc import Collection, Iterator
from pathlib import Path
from typing import Any

from graspaff.config import GraspaffConfig
from graspaff.markdown import markdown_table
from graspaff.registry import Registries

BEGIN = "<!-- settings-table:begin (python -m graspaff.settings_table --write docs/configs.md) -->"
END = "<!-- settings-table:end -->"
#: the plugins this repository ships; the tables cover these and no third party's
SHIPPED_PLUGINS = ("builtin", "perception", "sapien", "naive_bayes")

#: how a kind's implementation is chosen on the command line, where it differs from ``KIND=NAME``
CHOSEN_BY = {"reasoner": "+reasoner", "scene": "+scene"}

_FIELD = re.compile(r"^\s+(\w+)\s*:[^#]*?(?:#\s*(.*))?$")


def field_comments(cls: type) -> dict[str, str]:
    """Each field's comment in ``cls``'s source: the one on its line and the comment lines
    under it, or, for a field without one, the comment lines just above it."""
    try:
        source = inspect.getsource(cls)
    except (OSError, TypeError):
        return {}
    comments: dict[str, str] = {}
    last: str | None = None  # the field the comment lines under it may continue
    block: list[str] = []

    def flush() -> None:
        if block and last is not None:
            comments[last] = " ".join([comments[last], *block]).strip()
        block.clear()

    for line in source.splitlines()[1:]:
        stripped = line.strip()
        match = _FIELD.match(line)
        if stripped.startswith("#"):
            block.append(stripped.lstrip("#").strip())
        elif match and not stripped.startswith(("def ", "@", "return ")):
            name, trailing = match.group(1), match.group(2)
            if trailing:
                flush()
                comments[name] = trailing.strip()
            else:
                comments[name] = " ".join(block)
                block.clear()
            last = name
        else:
            flush()
            last = None
    flush()
    return comments


def _default(f: dataclasses.Field[Any]) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return "(required)"


def _value(value: Any) -> str:
    if value is None:
        return "`null`"
    if isinstance(value, bool):
        return f"`{str(value).lower()}`"
    if isinstance(value, str) and value == "(required)":
        return value
    if value == "":
        return '`""`'
    if isinstance(value, (list, tuple)):
        return "`[" + ", ".join(_value(v).strip("`") for v in value) + "]`"
    if isinstance(value, dict):
        return "`{" + ", ".join(f"{k}: {_value(v).strip('`')}" for k, v in value.items()) + "}`"
    return f"`{value}`"


def field_rows(cls: type, prefix: str = "") -> Iterator[tuple[str, str, str, str]]:
    """(key, type, default, meaning) of every field, nested dataclasses as dotted keys."""
    comments = field_comments(cls)
    for f in dataclasses.fields(cls):
        default = _default(f)
        key = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(default) and not isinstance(default, type):
            yield from field_rows(type(default), f"{key}.")
        else:
            yield (f"`{key}`", str(f.type), _value(default), comments.get(f.name, ""))


def _summary(cls: type) -> str:
    doc = inspect.getdoc(cls) or ""
    if doc.startswith(f"{cls.__name__}("):  # the signature dataclasses writes
        return ""
    return " ".join(doc.split("\n\n")[0].split())


def settings_markdown(registries: Registries, plugins: Collection[str] = SHIPPED_PLUGINS) -> str:
    """The root schema's table, then one table per kind of the implementations of ``plugins``."""
    header = ("key", "type", "default", "meaning")
    root = [
        row
        for row in field_rows(GraspaffConfig)
        # the stage and task nodes are tabled per implementation below
        if row[0].strip("`") not in registries.kinds
    ]
    parts = ["### Root schema (`graspaff.config.GraspaffConfig`)", markdown_table(header, root)]
    for kind, registry in registries.kinds.items():
        impls = [impl for impl in registry if impl.plugin in plugins]
        if not impls:
            continue
        parts.append(f"### `{kind}`")
        for impl in impls:
            config = impl.config
            title = f"`{CHOSEN_BY.get(kind, kind)}={impl.name}` — `{config.__qualname__}`"
            title += f" (plugin `{impl.plugin}`)"
            summary = _summary(config)
            parts.append(f"**{title}**" + (f": {summary}" if summary else ""))
            rows = [(f"`{kind}.{k.strip('`')}`", *rest) for k, *rest in field_rows(config)]
            parts.append(markdown_table(header, rows) if rows else "No settings.")
    return "\n\n".join(parts) + "\n"


def embedded_table(text: str) -> str:
    """The part of ``text`` between the markers."""
    try:
        start = text.index(BEGIN) + len(BEGIN)
        end = text.index(END, start)
    except ValueError:
        raise ValueError(f"the markers {BEGIN!r} and {END!r} are missing") from None
    return text[start:end].strip("\n") + "\n"


def replace_table(text: str, table: str) -> str:
    """``text`` with ``table`` between the markers."""
    embedded_table(text)  # the markers are there
    start = text.index(BEGIN) + len(BEGIN)
    end = text.index(END, start)
    return text[:start] + "\n\n" + table + "\n" + text[end:]


def main(argv: list[str] | None = None) -> None:
    from graspaff.plugins import load_registries

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", type=Path, help="rewrite the tables between the markers here")
    args = parser.parse_args(argv)
    table = settings_markdown(load_registries())
    if args.write is None:
        sys.stdout.write(table)
        return
    args.write.write_text(replace_table(args.write.read_text(), table))


if __name__ == "__main__":
    main()
