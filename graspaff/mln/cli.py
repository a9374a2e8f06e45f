"""Command line: ``graspaff-mln learn …`` and ``graspaff-mln query …`` (see ``--help``)."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from graspaff.argtypes import at_least

from .compiled import CompiledModel, compile_mln, split_queries
from .conf import PracmlnConf, read_conf
from .database import Database, read_databases
from .errors import MLNError
from .infer.driver import DEFAULT_BURN_IN, DEFAULT_CHAINS, DEFAULT_SAMPLES
from .learn import learn
from .model import MLN

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="graspaff-mln", description="Markov logic networks (pracmln formats)."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--conf",
        help="pracmln's learn.conf / query.conf: its mln, db, grammar, method and settings "
        "(files named in it are looked up beside it and in its mlns/ and dbs/ folders); "
        "options given here override it",
    )
    common.add_argument(
        "--mln", action="append", help=".mln file; repeat to concatenate files (or from --conf)"
    )
    common.add_argument(
        "--db",
        action="append",
        help=".db file (worlds separated by ---); repeatable (or from --conf)",
    )
    common.add_argument(
        "--grammar",
        default=None,
        choices=["prac", "standard"],
        type=str.lower,
        help="default: from --conf, else prac",
    )
    common.add_argument(
        "--max-groundings",
        type=at_least(1),
        default=None,
        help="refuse models with more ground formulas (default 20,000,000)",
    )
    lp = sub.add_parser("learn", parents=[common], help="learn weights by PLL/BPLL")
    lp.add_argument("-o", "--output", required=True, help="where to write the learnt .mln")
    lp.add_argument("--method", default=None, choices=["pll", "bpll"], help="default bpll")
    lp.add_argument(
        "--init",
        metavar="FILE",
        help="start from this .mln file's weights (same formulas as --mln); default: from 0, "
        "as pracmln",
    )
    lp.add_argument(
        "--prior-sigma", type=float, default=None, help="std of a zero-mean Gaussian prior"
    )
    lp.add_argument("--maxiter", type=at_least(1), default=500, help="at least 1")
    qp = sub.add_parser("query", parents=[common], help="marginal probabilities given evidence")
    qp.add_argument("--queries", help='comma-separated: predicates or formulas, e.g. "p,q(x,?y)"')
    qp.add_argument(
        "--method", default=None, choices=["exact", "gibbs", "mcsat"], help="default exact"
    )
    qp.add_argument("--seed", type=int, default=0)
    qp.add_argument(
        "--samples", type=at_least(1), default=None, help=f"per chain (default {DEFAULT_SAMPLES})"
    )
    qp.add_argument("--burn-in", type=at_least(0), default=DEFAULT_BURN_IN)
    qp.add_argument("--chains", type=at_least(1), default=DEFAULT_CHAINS, help="run together")
    qp.add_argument(
        "--open-world",
        action="store_true",
        help="no closed-world assumption for non-query atoms (with --conf: as its cw, cw_preds)",
    )
    qp.add_argument(
        "--json",
        action="store_true",
        help='print {"results": {...}} (samplers add "diagnostics": split R-hat per query)',
    )
    return parser


def _settings(args: argparse.Namespace) -> tuple[PracmlnConf | None, list[str], list[str]]:
    """The conf (if any) and the .mln/.db files, command-line options before the conf's."""
    conf = read_conf(args.conf, args.command) if args.conf else None
    if conf is not None and conf.method_problem and args.method is None:
        raise MLNError(conf.method_problem)
    for name in conf.ignored if conf else ():
        print(f"graspaff-mln: note: {args.conf}: {name!r} is not used", file=sys.stderr)
    mlns = args.mln or ([str(p) for p in conf.mln] if conf else [])
    dbs = args.db or ([str(p) for p in conf.db] if conf else [])
    if not mlns:
        raise MLNError("no .mln file: give --mln FILE (or a --conf naming its mln)")
    if not dbs:
        raise MLNError("no .db file: give --db FILE (or a --conf naming its db)")
    return conf, mlns, dbs


def _close(model: CompiledModel, db: Database, predicates: Sequence[str]) -> Database:
    """``db`` with every unlisted atom of ``predicates`` false (pracmln's ``cw_preds``)."""
    evidence = dict(db.evidence)
    for pred in predicates:
        decl = model.mln.predicates[pred]
        if decl.functional is not None and not decl.soft:
            raise MLNError(
                f"cw_preds: the closed-world assumption cannot apply to the functional "
                f"predicate {pred!r} (as in pracmln)"
            )
        for a in model.space.predicate_atoms(pred):
            evidence.setdefault(model.space.atom_args(int(a)), 0.0)
    return Database(evidence, dict(db.domains), db.source, db.world)


def _run(args: argparse.Namespace) -> int:
    conf, mln_files, db_files = _settings(args)
    grammar = args.grammar or (conf.grammar if conf and conf.grammar else "prac")
    mln = MLN.from_file(mln_files, grammar=grammar)
    # Query evidence may only use the constants the model knows, in every domain that has any.
    closed = (
        {d: v for d, v in mln.collect_domains().items() if v} if args.command == "query" else None
    )
    dbs: list[Database] = [
        db for path in db_files for db in read_databases(Path(path), mln, closed_domains=closed)
    ]
    if args.command == "learn":
        if not any(len(db) for db in dbs):
            raise MLNError(
                f"{', '.join(db_files)}: no true or false atom in any world; learning needs at "
                "least one world of evidence"
            )
        initial = None
        if args.init:
            initial = MLN.from_file(args.init, grammar=grammar)
        elif conf is not None and conf.use_initial_weights:
            initial = mln
        learn(
            mln,
            dbs,
            method=args.method or (conf.method if conf and conf.method else "bpll"),
            prior_sigma=args.prior_sigma
            if args.prior_sigma is not None
            else (conf.prior_sigma if conf else None),
            maxiter=args.maxiter,
            max_groundings=args.max_groundings,
            initial=initial,
        ).write(args.output)
        return 0
    if len(dbs) != 1:
        raise MLNError(f"query needs exactly one evidence world, got {len(dbs)}")
    query_text = args.queries if args.queries is not None else (conf.queries if conf else None)
    if query_text is None and conf is not None:
        # pracmln queries every atom the evidence leaves open when its conf names none.
        query_text = ",".join(mln.predicates)
        print(f"graspaff-mln: note: {args.conf} names no queries: all predicates", file=sys.stderr)
    if query_text is None:
        raise MLNError("no queries: give --queries (or a --conf with queries)")
    queries = split_queries(query_text)
    if not queries:
        raise MLNError(f"--queries {query_text!r} names no predicate or formula")
    cw_preds = conf.closed_world_preds if conf and not args.open_world else []
    for q in [*queries, *cw_preds]:
        if q.isidentifier() and q not in mln.predicates:
            raise MLNError(
                f"--queries: {q!r} is not a declared predicate ({', '.join(mln.predicates)})"
            )
    if conf is not None and conf.closed_world is not None and not args.open_world:
        closed_world = conf.closed_world
    else:
        closed_world = not args.open_world
    model = compile_mln(mln, databases=dbs, max_groundings=args.max_groundings)
    evidence = _close(model, dbs[0], cw_preds)
    method = args.method or (conf.method if conf and conf.method else "exact")
    settings = dict(
        seed=args.seed,
        samples=args.samples or (conf.samples if conf and conf.samples else DEFAULT_SAMPLES),
        burn_in=args.burn_in,
        chains=args.chains,
        closed_world=closed_world,
    )
    output: dict[str, object] = {}
    if method == "exact":
        results = model.query(evidence, queries, **settings)
    else:
        results, output["diagnostics"] = model.sample_query(evidence, queries, method, **settings)
    if args.json:
        print(json.dumps({"results": results, **output}, indent=2))
    else:
        width = max((len(k) for k in results), default=0)
        for name, p in results.items():
            print(f"{name:<{width}}  {p:.6f}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; errors print one line to stderr and return exit status 2."""
    args = _parser().parse_args(argv)
    try:
        return _run(args)
    except (MLNError, OSError) as exc:
        print(f"graspaff-mln: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
