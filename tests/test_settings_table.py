"""The settings reference in docs/configs.md is the one the config dataclasses give."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pytest

from graspaff.markdown import markdown_table
from graspaff.plugins import get_plugin_manager, load_registries
from graspaff.settings_table import (
    BEGIN,
    END,
    SHIPPED_PLUGINS,
    embedded_table,
    field_comments,
    field_rows,
    replace_table,
    settings_markdown,
)

CONFIGS = Path(__file__).resolve().parents[1] / "docs" / "configs.md"


@dataclass
class Inner:
    depth: int = 2  # how deep


@dataclass
class Example:
    """An example schema."""

    plain: float = 0.5
    mode: str = "a"  # a | b: the mode
    # of the two, the first
    scale: float = 1.0  # metres
    # the stride, as a block above
    # a field without a comment of its own
    stride: int | None = None
    inner: Inner = field(default_factory=Inner)
    names: list[str] = field(default_factory=lambda: ["x", "y"])  # names, last field
    # continued under it


def test_field_comments_beside_under_and_above() -> None:
    assert field_comments(Example) == {
        "plain": "",
        "mode": "a | b: the mode of the two, the first",
        "scale": "metres",
        "stride": "the stride, as a block above a field without a comment of its own",
        "inner": "",
        "names": "names, last field continued under it",
    }


def test_field_rows_flatten_nested_and_escape() -> None:
    rows = list(field_rows(Example))
    assert rows[0] == ("`plain`", "float", "`0.5`", "")
    assert rows[4] == ("`inner.depth`", "int", "`2`", "how deep")
    assert rows[5][2] == "`[x, y]`"
    table = markdown_table(("key", "type", "default", "meaning"), rows)
    assert "| `stride` | int \\| None | `null` |" in table
    assert "a \\| b: the mode" in table


def test_replace_table_keeps_the_rest() -> None:
    text = f"intro\n{BEGIN}\nold\n{END}\nrest\n"
    out = replace_table(text, "new\n")
    assert out.startswith("intro\n") and out.endswith(f"{END}\nrest\n")
    assert embedded_table(out) == "new\n"
    with pytest.raises(ValueError, match="markers"):
        embedded_table("no markers")


@pytest.mark.slow  # loads every shipped plugin (about 10 s on 2 busy cores)
def test_committed_settings_table_is_current() -> None:
    pm = get_plugin_manager()
    missing = [name for name in SHIPPED_PLUGINS if pm.get_plugin(name) is None]
    if missing:
        pytest.skip(f"plugins not installed: {', '.join(missing)} (pip install -e plugins/...)")
    expected = settings_markdown(load_registries(pm))
    committed = embedded_table(CONFIGS.read_text())
    assert committed == expected, (
        "docs/configs.md's settings tables differ from the config dataclasses; run "
        "python -m graspaff.settings_table --write docs/configs.md"
    )
