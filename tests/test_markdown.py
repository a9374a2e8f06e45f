"""The markdown tables the docs are made of (settings reference, benchmark tables)."""

from __future__ import annotations

import datetime
import re

from graspaff.markdown import markdown_table, measured_on


def test_table_has_a_header_a_rule_and_a_row_each() -> None:
    table = markdown_table(("a", "b"), [(1, "x | y"), (2.5, "two\nlines")])
    assert table.splitlines() == [
        "| a | b |",
        "|---|---|",
        "| 1 | x \\| y |",
        "| 2.5 | two lines |",
    ]


def test_measured_on_names_todays_date_and_the_cores() -> None:
    line = measured_on()
    today = datetime.datetime.now(datetime.UTC).date().isoformat()
    assert line.startswith(f"measured {today} on a ")
    assert re.search(r"\d+-core ", line)
