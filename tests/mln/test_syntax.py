from __future__ import annotations

import math

import pytest

from graspaff.mln import MLN, MLNError, MLNEvidenceError, MLNSyntaxError, read_databases
from graspaff.mln.logic import (
    And,
    Atom,
    Const,
    Equal,
    Exists,
    Iff,
    Implies,
    Not,
    Or,
    Var,
    atoms_of,
)
from graspaff.mln.syntax import _PlainConjunctions, parse_formula, parse_weight

PREDS = "p(dom)\nq(dom, dom)\nr(dom, val!)\ns(dom, val?)\n"


def test_prac_grammar_variables_and_constants() -> None:
    node = parse_formula("q(?x, Anna) ^ q(?x, bob)")
    assert node == And((Atom("q", (Var("x"), Const("Anna"))), Atom("q", (Var("x"), Const("bob")))))


def test_standard_grammar_variables_and_constants() -> None:
    node = parse_formula("q(x, Anna) v !p(B)", grammar="Standard")
    assert node == Or((Atom("q", (Var("x"), Const("Anna"))), Not(Atom("p", (Const("B"),)))))


def test_connective_precedence_and_parentheses() -> None:
    node = parse_formula("p(?x) ^ p(?y) v p(?z) => p(?w) <=> p(?v)")
    assert isinstance(node, Iff)
    assert isinstance(node.left, Implies)
    assert isinstance(node.left.left, Or)
    assert isinstance(node.left.left.args[0], And)
    assert isinstance(parse_formula("p(?x) ^ (p(?y) v p(?z))"), And)


def test_exist_equality_and_inequality() -> None:
    node = parse_formula("EXIST ?y,?z (q(?x,?y) ^ ?y =/= ?z ^ ?x = Bob)")
    assert isinstance(node, Exists) and node.variables == ("y", "z")
    body = node.body
    assert isinstance(body, And)
    assert body.args[1] == Not(Equal(Var("y"), Var("z")))
    assert body.args[2] == Equal(Var("x"), Const("Bob"))


def test_numeric_and_dashed_constants() -> None:
    node = parse_formula("r(?c, 3-2) v r(?c, -1) v r(?c, 23)")
    assert isinstance(node, Or)
    assert [a.args[1] for a in node.args if isinstance(a, Atom)] == [
        Const("3-2"),
        Const("-1"),
        Const("23"),
    ]


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("1.5", 1.5),
        ("log(0.67)", math.log(0.67)),
        ("-2.5*3", -7.5),
        ("1/3", 1 / 3),
        ("2**3", 8.0),
        ("logx(0)", -100.0),
        ("inf", math.inf),
    ],
)
def test_weight_expressions(text: str, value: float) -> None:
    assert parse_weight(text) == pytest.approx(value)


def test_weight_expression_rejects_code() -> None:
    with pytest.raises(MLNSyntaxError):
        MLN.from_text(PREDS + "__import__(os) p(?x)\n")


def test_declarations_and_markers() -> None:
    mln = MLN.from_text("dom = {A, B}\nval = {1, 2, 3}\n" + PREDS + "0.5 p(?x)\n")
    assert mln.domains == {"dom": ("A", "B"), "val": ("1", "2", "3")}
    assert mln.predicates["r"].functional == 1 and not mln.predicates["r"].soft
    assert mln.predicates["s"].functional == 1 and mln.predicates["s"].soft
    assert mln.predicates["q"].functional is None


def test_hard_formulas_fixweight_and_comments() -> None:
    text = (
        PREDS
        + "// comment\n/* block\ncomment */\np(?x) => q(?x,?x).\n"
        + "#fixweight\nlog(2) p(?x) // tail\ninf q(?x,?y)\n"
    )
    mln = MLN.from_text(text)
    assert [f.hard for f in mln.formulas] == [True, False, True]
    assert mln.formulas[1].fixweight and mln.formulas[1].weight == pytest.approx(math.log(2))


def test_templates_plus_star_and_unique() -> None:
    mln = MLN.from_text(
        "dom = {A}\nval = {1, 2, 3}\n"
        + PREDS
        + "0 *p(?x) ^ r(?x, +?v)\n#unique{+?a,+?b}\n0 r(?x,+?a) ^ s(?x,+?b)\n"
    )
    expanded = mln.expand(mln.collect_domains())
    first = [f for f in expanded if "p" in mln.format(f)]
    assert len(first) == 6  # two signs x three values
    assert sum("!p" in mln.format(f) for f in first) == 3
    pairs = [mln.format(f) for f in expanded if "s(" in mln.format(f)]
    # pracmln: combinations of distinct values of {1,2,3}, in domain order
    assert pairs == ["r(?x,1) ^ s(?x,2)", "r(?x,1) ^ s(?x,3)", "r(?x,2) ^ s(?x,3)"]


def test_syntax_error_names_file_line_and_expectation() -> None:
    with pytest.raises(MLNSyntaxError) as err:
        MLN.from_text(PREDS + "0.5 p(?x) ^\n", source="model.mln")
    msg = str(err.value)
    assert "model.mln:5" in msg and "expected" in msg
    assert err.value.line == 5


def test_undeclared_predicate_is_a_syntax_error() -> None:
    with pytest.raises(MLNSyntaxError, match="declared predicate"):
        MLN.from_text(PREDS + "1 nope(?x)\n", source="m.mln")


def test_weight_and_period_together_is_an_error() -> None:
    with pytest.raises(MLNSyntaxError, match="not both"):
        MLN.from_text(PREDS + "1 p(?x).\n")


def test_databases_true_false_soft_and_separators() -> None:
    mln = MLN.from_text(PREDS)
    dbs = read_databases("p(A)\n!p(B)\n0.7 q(A,B)\n---\ndom = {C}\np(C)\n", mln)
    assert len(dbs) == 2
    assert dbs[0].evidence == {("p", ("A",)): 1.0, ("p", ("B",)): 0.0, ("q", ("A", "B")): 0.7}
    assert dbs[1].domains == {"dom": ["C"]}


def test_database_errors() -> None:
    mln = MLN.from_text(PREDS)
    with pytest.raises(MLNEvidenceError, match="unknown predicate 'zzz'"):
        read_databases("p(A)\nzzz(A)\n", mln)
    with pytest.raises(MLNEvidenceError, match="arguments"):
        read_databases("q(A)\n", mln)
    with pytest.raises(MLNSyntaxError, match=r"<string>:1"):
        read_databases("p(?x)\n", mln)
    with pytest.raises(MLNError):
        read_databases("1.5 p(A)\n", mln)


def test_round_trip() -> None:
    text = (
        "dom = {A, B}\nval = {1, 2}\n"
        + PREDS
        + "#fixweight\n0.25 p(?x) => EXIST ?y (q(?x,?y) ^ ?x =/= ?y)\n"
        + "-1.5 !(p(?x) v q(?x,A)) <=> r(?x,1)\n"
        + "#unique{+?a,+?b}\n0 r(?x,+?a) ^ s(?x,+?b)\nq(?x,?y) ^ ?x = ?y.\n0.1 *p(?x)\n"
    )
    mln = MLN.from_text(text)
    again = MLN.from_text(mln.to_text())
    assert again.formulas == mln.formulas
    assert again.predicates == mln.predicates
    assert again.domains == mln.domains


def test_round_trip_standard_grammar() -> None:
    mln = MLN.from_text(
        "person(p)\nfriends(p, p)\n1.1 friends(x, y) ^ person(x) => person(Anna)\n",
        grammar="Standard",
    )
    again = MLN.from_text(mln.to_text(), grammar="Standard")
    assert again.formulas == mln.formulas


def test_authors_files_parse(data_dir) -> None:  # type: ignore[no-untyped-def]
    mln = MLN.from_file([data_dir / "predicate.txt", data_dir / "formula.txt"])
    assert len(mln.predicates) == 7 and len(mln.formulas) == 2
    assert mln.formulas[0].unique == ("a", "g")
    dbs = read_databases(data_dir / "data.txt", mln)
    assert len(dbs) == 703 and all(len(db) == 7 for db in dbs)
    domains = mln.collect_domains(dbs)
    assert {"3-2", "-1", "23"} <= set(domains["region"])
    assert len(mln.expand(domains)) == 11_700 + 13_650
    learnt = MLN.from_file(data_dir / "learnt_mln.mln")
    assert len(learnt.formulas) == 14_430
    weights = learnt.weights
    assert ((weights > 0).sum(), (weights < 0).sum(), (weights == 0).sum()) == (201, 4377, 9852)


PLAIN_LINES = {
    "PRAC": [
        "p(?x)",
        "!p(?x)",
        "q(?x, Anna) ^ !q(?x,bob) ^ p( A1 )",
        "! q(?x,?y)^p(?y)",
        "v(?x) ^ q(?x, v)",
    ],
    "Standard": [
        "p(x)",
        "!p(Bob)",
        "q(x, Anna) ^ !q(x,bob) ^ p( A1 )",
        "! q(x,y)^p(_y) ^ p(9)",
        "v(x) ^ q(x, v)",
    ],
}
OTHER_LINES = {
    "PRAC": ["p(?x) v p(?y)", "EXIST(?x) ^ p(?x)", "p(A.b) ^ p(?x)", "*p(?x) ^ p(+?y)"],
    "Standard": ["p(x) => p(y)", "EXISTS(x)", "p(a-b) ^ p(x)", "p(?x) ^ p(y)", "p(x) ^ x = B"],
}


@pytest.mark.parametrize("grammar", ["PRAC", "Standard"])
def test_plain_conjunctions_parse_as_the_general_parser(grammar: str) -> None:
    plain = _PlainConjunctions(grammar)
    for text in PLAIN_LINES[grammar]:
        parsed = plain.parse(text)
        assert parsed is not None, text
        assert parsed[0] == parse_formula(text, grammar), text
        assert parsed[1] == list(atoms_of(parsed[0]))
    for text in OTHER_LINES[grammar]:
        assert plain.parse(text) is None, text


def test_mln_file_of_plain_and_other_lines() -> None:
    text = PREDS + "\n".join(
        [
            "logx(0.5) p(?x) ^ !q(?x, A)",
            "1.5 q(?x, ?y) v p(?x)",
            "logx(0.5) !p(B)",
            "p(?x) ^ q(?x, ?y).",
            "-inf p(A) ^ p(B)",
        ]
    )
    formulas = MLN.from_text(text).formulas
    assert [f.body for f in formulas] == [
        parse_formula("p(?x) ^ !q(?x, A)"),
        parse_formula("q(?x, ?y) v p(?x)"),
        parse_formula("!p(B)"),
        parse_formula("p(?x) ^ q(?x, ?y)"),
        Not(parse_formula("p(A) ^ p(B)")),
    ]
    assert [f.weight for f in formulas] == [math.log(0.5), 1.5, math.log(0.5), math.inf, math.inf]
    with pytest.raises(MLNSyntaxError, match=r"<string>:5:1: .*declared predicate"):
        MLN.from_text(PREDS + "p(?x) ^ t(?x)")
    with pytest.raises(MLNSyntaxError, match=r"<string>:5:1: .*2 arguments for q"):
        MLN.from_text(PREDS + "p(?x) ^ q(?x)")
