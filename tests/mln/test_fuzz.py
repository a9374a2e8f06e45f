from __future__ import annotations

from contextlib import suppress

from hypothesis import given, settings
from hypothesis import strategies as st

from graspaff.mln import MLN, MLNError, read_databases

ALPHABET = st.sampled_from(
    [*list("pq(?x,+*!^v=>/<.{}#-0123456789 \n\tAaBb_'\""), "EXIST ", "//", "---", "inf", "log("]
)
TEXTS = st.lists(ALPHABET, max_size=60).map("".join)
BASE = MLN.from_text("p(dom)\nq(dom, val!)\n")


@settings(max_examples=300, deadline=None)
@given(TEXTS, st.sampled_from(["PRAC", "Standard"]))
def test_mln_parser_raises_only_engine_errors(text: str, grammar: str) -> None:
    with suppress(MLNError):
        MLN.from_text("p(dom)\nq(dom, val!)\n" + text, grammar=grammar)


@settings(max_examples=300, deadline=None)
@given(TEXTS)
def test_db_parser_raises_only_engine_errors(text: str) -> None:
    with suppress(MLNError):
        read_databases(text + "\n", BASE)


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=40))
def test_arbitrary_unicode(text: str) -> None:
    for parse in (lambda: MLN.from_text(text), lambda: read_databases(text + "\n", BASE)):
        with suppress(MLNError):
            parse()
