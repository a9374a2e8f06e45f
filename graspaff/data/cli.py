"""``graspaff-data``: import the authors' dataset, or write the embedded worlds to a file."""

from __future__ import annotations

import argparse
import sys

from graspaff.argtypes import at_least, share
from graspaff.data import DatasetError, embedded_worlds, format_worlds, import_dataset, write_atomic


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="graspaff-data", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    imp = sub.add_parser(
        "import", help="check a dataset folder (or URL) and store it in the data home"
    )
    imp.add_argument("source", help="folder or URL holding data.txt, ... and SHA256SUMS")
    imp.add_argument(
        "--name", default="ardon2019", help="a plain identifier: the folder in the data home"
    )
    emb = sub.add_parser("embedded", help="write the embedded catalogue's worlds as a pracmln .db")
    emb.add_argument("-o", "--output", required=True)
    emb.add_argument("-n", type=at_least(1), default=1000, help="worlds to write (at least 1)")
    emb.add_argument("--seed", type=at_least(0), default=0)
    emb.add_argument("--noise", type=share, default=0.1, help="from 0 to 1")
    args = parser.parse_args(argv)
    try:
        if args.command == "import":
            print(import_dataset(args.source, args.name))
        else:
            write_atomic(args.output, format_worlds(embedded_worlds(args.n, args.seed, args.noise)))
    except DatasetError as exc:
        print(f"graspaff-data: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"graspaff-data: {exc.filename or ''}: {exc.strerror}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
