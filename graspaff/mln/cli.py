"""Command line: ``graspaff-mln learn …`` and ``graspaff-mln query …`` (see ``--help``)."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from graspaff.argtypes import at_least

from .compiled import compile_mln, split_queries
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
        "--mln", action="append", required=True, help=".mln file; repeat to concatenate files"
    )
    common.add_argument(
        "--db",
        action="append",
        required=True,
        help=".db file (worlds separated by ---); repeatable",
    )
    common.add_argument("--grammar", default="prac", choices=["prac", "standard"], type=str.lower)
    common.add_argument(
        "--max-groundings",
        type=at_least(1),
        default=None,
        help="refuse models with more ground formulas (default 20,000,000)",
    )
    lp = sub.add_parser("learn", parents=[common], help="learn weights by PLL/BPLL")
    lp.add_argument("-o", "--output", required=True, help="where to write the learnt .mln")
    lp.add_argument("--method", default="bpll", choices=["pll", "bpll"])
    lp.add_argument(
        "--prior-sigma", type=float, default=None, help="std of a zero-mean Gaussian prior"
    )
    lp.add_argument("--maxiter", type=at_least(1), default=500, help="at least 1")
    qp = sub.add_parser("query", parents=[common], help="marginal probabilities given evidence")
    qp.add_argument(
        "--queries", required=True, help='comma-separated: predicates or formulas, e.g. "p,q(x,?y)"'
    )
    qp.add_argument("--method", default="exact", choices=["exact", "gibbs", "mcsat"])
    qp.add_argument("--seed", type=int, default=0)
    qp.add_argument("--samples", type=at_least(1), default=DEFAULT_SAMPLES, help="per chain")
    qp.add_argument("--burn-in", type=at_least(0), default=DEFAULT_BURN_IN)
    qp.add_argument("--chains", type=at_least(1), default=DEFAULT_CHAINS, help="run together")
    qp.add_argument(
        "--open-world", action="store_true", help="no closed-world assumption for non-query atoms"
    )
    qp.add_argument(
        "--json",
        action="store_true",
        help='print {"results": {...}} (samplers add "diagnostics": split R-hat per query)',
    )
    return parser


def _run(args: argparse.Namespace) -> int:
    mln = MLN.from_file(args.mln, grammar=args.grammar)
    # Query evidence may only use the constants the model knows, in every domain that has any.
    closed = (
        {d: v for d, v in mln.collect_domains().items() if v} if args.command == "query" else None
    )
    dbs: list[Database] = [
        db for path in args.db for db in read_databases(Path(path), mln, closed_domains=closed)
    ]
    if args.command == "learn":
        if not any(len(db) for db in dbs):
            raise MLNError(
                f"{', '.join(args.db)}: no true or false atom in any world; learning needs at "
                "least one world of evidence"
            )
        learn(
            mln,
            dbs,
            method=args.method,
            prior_sigma=args.prior_sigma,
            maxiter=args.maxiter,
            max_groundings=args.max_groundings,
        ).write(args.output)
        return 0
    if len(dbs) != 1:
        raise MLNError(f"query needs exactly one evidence world, got {len(dbs)}")
    queries = split_queries(args.queries)
    if not queries:
        raise MLNError(f"--queries {args.queries!r} names no predicate or formula")
    for q in queries:
        if q.isidentifier() and q not in mln.predicates:
            raise MLNError(
                f"--queries: {q!r} is not a declared predicate ({', '.join(mln.predicates)})"
            )
    model = compile_mln(mln, databases=dbs, max_groundings=args.max_groundings)
    settings = dict(
        seed=args.seed,
        samples=args.samples,
        burn_in=args.burn_in,
        chains=args.chains,
        closed_world=not args.open_world,
    )
    output: dict[str, object] = {}
    if args.method == "exact":
        results = model.query(dbs[0], queries, **settings)
    else:
        results, output["diagnostics"] = model.sample_query(
            dbs[0], queries, args.method, **settings
        )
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
