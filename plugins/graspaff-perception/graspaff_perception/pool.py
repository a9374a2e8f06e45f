"""Pool the views of several ``task=eval_perception`` runs into one d_h per shape context.

One eval seed gives a few dozen views a context, and a context's mean over them moves by
more than the gap to the paper's figure with one or two views (a boundary pixel seen
edge-on); whether a figure is met is a question for many seeds' views together::

    graspaff -m task=eval_perception task.seed=0,1,2,3
    python -m graspaff_perception.pool multirun/2026-12-18/10-00-00 --json pooled.json

Every ``perception_eval.json`` under the paths (files or folders, searched recursively) is
read; runs are grouped by their ``perception`` / ``regions`` names, and within a group the
per-view 3-D d_h of all seeds are pooled: the mean, its bootstrap 95 % interval
(:func:`graspaff_perception.metrics.bootstrap_ci`), each seed's mean, and a verdict against
the paper's figure: ``met`` (the whole interval at or under it), ``not met`` (the whole
interval over it) or ``undecided``.  Two runs of one seed in a group would count the same
views twice and are refused, as is a file that is not an eval result.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from graspaff_perception.metrics import PAPER_HAUSDORFF, bootstrap_ci
from graspaff_perception.svm import atomic_write_text
from graspaff_perception.tasks import CONTEXTS, RESULT_FILE


class PoolError(ValueError):
    """An input that cannot be pooled; the message names the file and the field."""


def eval_files(paths: Sequence[Path]) -> list[Path]:
    """The eval results named: files as given, folders searched for ``perception_eval.json``."""
    out: list[Path] = []
    for p in paths:
        if p.is_dir():
            out.extend(sorted(p.rglob(RESULT_FILE)))
        elif p.is_file():
            out.append(p)
        else:
            raise PoolError(f"{p}: no such file or folder")
    if not out:
        raise PoolError(f"no {RESULT_FILE} under {', '.join(map(str, paths))}")
    return out


def read_eval(path: Path) -> dict[str, Any]:
    """One eval result, checked for what pooling needs."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise PoolError(f"{path}: not readable as JSON ({exc})") from exc
    if not isinstance(data, dict):
        raise PoolError(
            f"{path}: expected a JSON object (a {RESULT_FILE}), got {type(data).__name__}"
        )
    if not isinstance(data.get("seed"), int):
        raise PoolError(f"{path}: field 'seed' missing or not an integer")
    views = data.get("hausdorff_views")
    if not isinstance(views, dict):
        raise PoolError(
            f"{path}: field 'hausdorff_views' missing (a result written before per-view values "
            "were kept: run task=eval_perception again)"
        )
    for c in CONTEXTS:
        got = views.get(c, [])
        if not isinstance(got, list) or not all(
            isinstance(x, (int, float)) and math.isfinite(x) for x in got
        ):
            raise PoolError(f"{path}: field 'hausdorff_views.{c}' must be a list of finite numbers")
    return data


def verdict(ci: tuple[float, float] | None, paper: float) -> str:
    """``met`` when the whole interval is at or under the paper's figure, ``not met`` when it
    is all over it, else ``undecided`` (``no views`` without an interval)."""
    if ci is None:
        return "no views"
    if ci[1] <= paper:
        return "met"
    return "not met" if ci[0] > paper else "undecided"


def pool(
    results: Sequence[tuple[Path, Mapping[str, Any]]],
    rng: np.random.Generator,
    n_boot: int = 2000,
) -> dict[str, Any]:
    """Groups (``perception/regions``) → pooled d_h per context (see the module docstring)."""
    groups: dict[str, list[tuple[Path, Mapping[str, Any]]]] = {}
    for path, r in results:
        label = f"{r.get('perception', '?')}/{r.get('regions', '?')}"
        groups.setdefault(label, []).append((path, r))
    out: dict[str, Any] = {}
    for label, runs in sorted(groups.items()):
        seen: dict[int, Path] = {}
        for path, r in runs:
            if r["seed"] in seen:
                raise PoolError(
                    f"{seen[r['seed']]} and {path} are both task.seed={r['seed']} of {label}: "
                    "pooling them counts the same views twice (pool each variant's runs apart)"
                )
            seen[r["seed"]] = path
        contexts = {}
        for c in CONTEXTS:
            per_seed = {
                str(r["seed"]): float(np.mean(r["hausdorff_views"][c]))
                for _, r in runs
                if r["hausdorff_views"].get(c)
            }
            views = [x for _, r in runs for x in r["hausdorff_views"].get(c, [])]
            ci = bootstrap_ci(views, rng, n_boot)
            paper = PAPER_HAUSDORFF[c]
            contexts[c] = {
                "n_views": len(views),
                "mean": float(np.mean(views)) if views else None,
                "ci95": None if ci is None else list(ci),
                "paper": paper,
                "verdict": verdict(ci, paper),
                "per_seed": per_seed,
            }
        out[label] = {
            "seeds": sorted(seen),
            "files": [str(p) for _, p in sorted(seen.items())],
            "contexts": contexts,
        }
    return out


def to_rich(label: str, group: Mapping[str, Any]) -> Table:
    """One group's pooled table: a row per shape context."""
    seeds = ", ".join(map(str, group["seeds"]))
    table = Table(title=f"{label}: pooled 3-D d_h, eval seeds {seeds}")
    for col in ("context", "views", "mean", "95 % interval", "paper", "verdict", "seed means"):
        table.add_column(col, justify="left" if col in ("context", "verdict") else "right")
    for c, s in group["contexts"].items():
        if s["mean"] is None:
            table.add_row(c, "0", "—", "—", f"{s['paper']}", s["verdict"], "")
            continue
        lo, hi = s["ci95"]
        table.add_row(
            c,
            str(s["n_views"]),
            f"{s['mean']:.4f}",
            f"{lo:.4f}-{hi:.4f}",
            f"{s['paper']}",
            s["verdict"],
            " ".join(f"{m:.4f}" for m in s["per_seed"].values()),
        )
    return table


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m graspaff_perception.pool", description=__doc__)
    ap.add_argument("paths", nargs="+", type=Path, help=f"{RESULT_FILE} files or folders")
    ap.add_argument("--json", type=Path, help="also write the pooled table here (atomically)")
    ap.add_argument("--boot", type=int, default=2000, help="bootstrap resamples (2000)")
    ap.add_argument("--seed", type=int, default=0, help="the bootstrap's random seed (0)")
    args = ap.parse_args(argv)
    console = Console()
    try:
        if args.boot < 1:
            raise PoolError(f"--boot must be at least 1, got {args.boot}")
        files = eval_files(args.paths)
        pooled = pool(
            [(f, read_eval(f)) for f in files], np.random.default_rng(args.seed), args.boot
        )
    except PoolError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for label, group in pooled.items():
        console.print(to_rich(label, group))
    if args.json:
        atomic_write_text(args.json, json.dumps(pooled, indent=1) + "\n")
        console.print(f"written to {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
