"""Combining a multirun's per-job results: the Hydra callback and the tasks' tables.

At the end of a multirun, :class:`CombineResults` finds the tasks the sweep's jobs ran (each
job's saved ``.hydra/config.yaml``) and calls each task's ``combine(sweep_dir, console)``
(:class:`graspaff.hookspecs.CombinesSweep`); a task without one is not combined.  The shipped
tasks combine with the functions here, each writing into the sweep folder (atomically) and
printing its table:

* ``task=zero_shot`` (``graspaff -m task=zero_shot +reasoner=mln,l1_logistic
  features=visual,categorical``): every job's ``zero_shot.json`` into one table, rows reasoners
  and columns feature sets, as ``combined.json``, ``combined.csv`` and ``combined.md``
  (:func:`write_combined`);
* ``task=robot_trials`` (``graspaff -m task=robot_trials
  +reasoner=mln,l1_logistic,decision_tree,svm_kb``, or shards ``task.shard=0,1,2
  task.num_shards=3``): every job's ``robot_trials.json``; jobs of the same reasoner and feature
  set (the shards of one experiment) are merged trial by trial and re-aggregated, and one row
  per (reasoner, features) is written as ``combined_robot_trials.{json,csv,md}`` with the
  figure ``combined_robot_trials.png`` (:func:`write_combined_trials`);
* ``task=detection`` (``graspaff -m task=detection
  +reasoner=mln,l1_logistic,decision_tree,svm_kb features=all_location,categorical``): every
  job's ``detection.json``, one row per (reasoner, features) with the zero-shot and seen rates,
  as ``combined_detection.{json,md}`` (:func:`write_combined_detection`).

A sweep whose jobs all failed writes nothing.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException
from rich.console import Console
from rich.table import Table

from graspaff.data import write_atomic
from graspaff.hookspecs import CombinesSweep
from graspaff.registry import Registries

RESULT_NAME = "zero_shot.json"
FEATURE_ORDER = ("visual", "categorical", "all_location")
REASONER_ORDER = ("mln", "svm_kb", "decision_tree", "l1_logistic")


def job_results(sweep_dir: Path, name: str, keys: Iterable[str]) -> list[dict[str, Any]]:
    """Every readable ``name`` under ``sweep_dir`` (its job folders, one level down or two)
    that is a JSON object with ``keys``, in job-folder order, each with its ``job_dir``."""
    results = []
    for path in sorted([*sweep_dir.glob(f"*/{name}"), *sweep_dir.glob(f"*/*/{name}")]):
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(data, dict) and set(keys) <= set(data):
            data["job_dir"] = str(path.parent.relative_to(sweep_dir))
            results.append(data)
    return results


def collect(sweep_dir: Path) -> list[dict[str, Any]]:
    """Every readable zero-shot job result under ``sweep_dir``."""
    return job_results(sweep_dir, RESULT_NAME, ("reasoner", "features", "mean_auc", "std_auc"))


def _ordered(names: Iterable[str], preferred: Sequence[str]) -> list[str]:
    names = set(names)
    return [n for n in preferred if n in names] + sorted(names - set(preferred))


def combine(results: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The combined table: ``cells[reasoner][features] = {mean_auc, std_auc, seeds, job_dir}``.
    Where two jobs share a cell, the later job folder wins."""
    cells: dict[str, dict[str, dict[str, Any]]] = {}
    for r in sorted(results, key=lambda r: str(r.get("job_dir", ""))):
        cells.setdefault(str(r["reasoner"]), {})[str(r["features"])] = {
            "mean_auc": float(r["mean_auc"]),
            "std_auc": float(r["std_auc"]),
            "seeds": list(r.get("seeds", [])),
            "job_dir": r.get("job_dir", ""),
        }
    reasoners = _ordered(cells, REASONER_ORDER)
    features = _ordered({f for row in cells.values() for f in row}, FEATURE_ORDER)
    return {
        "metric": "mean one-vs-rest ROC AUC over affordances (zero-shot split)",
        "reasoners": reasoners,
        "features": features,
        "cells": cells,
    }


def _cell(table: Mapping[str, Any], reasoner: str, features: str) -> Mapping[str, Any] | None:
    cell: Mapping[str, Any] | None = table["cells"].get(reasoner, {}).get(features)
    return cell


def to_csv(table: Mapping[str, Any]) -> str:
    lines = ["reasoner," + ",".join(f"{f}_mean,{f}_std" for f in table["features"])]
    for r in table["reasoners"]:
        values = []
        for f in table["features"]:
            c = _cell(table, r, f)
            values += [f"{c['mean_auc']:.4f}", f"{c['std_auc']:.4f}"] if c else ["", ""]
        lines.append(",".join([r, *values]))
    return "\n".join(lines) + "\n"


def to_markdown(table: Mapping[str, Any]) -> str:
    lines = [
        "| reasoner | " + " | ".join(table["features"]) + " |",
        "|---|" + "---|" * len(table["features"]),
    ]
    for r in table["reasoners"]:
        row = []
        for f in table["features"]:
            c = _cell(table, r, f)
            row.append(f"{c['mean_auc']:.3f} ± {c['std_auc']:.3f}" if c else "—")
        lines.append(f"| {r} | " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def to_rich(table: Mapping[str, Any]) -> Table:
    out = Table(title="zero-shot ROC AUC (mean ± std over seeds)")
    out.add_column("reasoner", overflow="fold")
    for f in table["features"]:
        out.add_column(f, justify="right", overflow="fold")
    for r in table["reasoners"]:
        cells = []
        for f in table["features"]:
            c = _cell(table, r, f)
            cells.append(f"{c['mean_auc']:.3f} ± {c['std_auc']:.3f}" if c else "—")
        out.add_row(r, *cells)
    return out


TRIALS_RESULT = "robot_trials.json"


def collect_trials(sweep_dir: Path) -> list[dict[str, Any]]:
    """Every readable ``robot_trials.json`` under ``sweep_dir`` (one or two levels down)."""
    return job_results(sweep_dir, TRIALS_RESULT, ("reasoner", "features", "trials"))


def combine_trials(results: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """One row per (reasoner, features): the trials of its jobs merged by trial id (a later
    job folder wins) and re-aggregated (:func:`graspaff.trials.aggregate.aggregate`)."""
    from graspaff.trials.aggregate import aggregate

    merged: dict[str, dict[str, Any]] = {}
    jobs: dict[str, list[str]] = {}
    for r in sorted(results, key=lambda r: str(r.get("job_dir", ""))):
        label = f"{r['reasoner']}/{r['features']}"
        trials = merged.setdefault(label, {})
        for t in r["trials"]:
            trials[str(t["id"])] = t
        jobs.setdefault(label, []).append(str(r.get("job_dir", "")))
    order = {name: i for i, name in enumerate(REASONER_ORDER)}
    labels = sorted(merged, key=lambda s: (order.get(s.split("/")[0], len(order)), s))
    rows = {}
    for label in labels:
        table = aggregate(merged[label].values())
        rows[label] = {
            "per_shape": table["per_shape"],
            "overall": table["overall"],
            "failures": table["failures"],
            "n_trials": len(merged[label]),
            "jobs": jobs[label],
        }
    return {"metric": "robot trials per shape context (Table II)", "rows": rows}


def trials_to_markdown(table: Mapping[str, Any]) -> str:
    from graspaff.metrics import SHAPE_CONTEXTS
    from graspaff.trials.aggregate import PAPER_AVG

    head = [*SHAPE_CONTEXTS, "overall"]
    lines = [
        "| reasoner/features | n | " + " | ".join(f"{c} det/d_h/grasp/avg" for c in head) + " |",
        "|---|---:|" + "---|" * len(head),
    ]

    def cell(s: Mapping[str, Any] | None) -> str:
        if not s:
            return "—"
        f = [
            "—" if s.get(k) is None else (f"{s[k]:.3f}" if k == "d_h" else f"{s[k]:.1f}")
            for k in ("detection", "d_h", "grasp", "avg")
        ]
        return " / ".join(f)

    for label, row in table["rows"].items():
        cells = [cell(row["per_shape"].get(c)) for c in SHAPE_CONTEXTS] + [cell(row["overall"])]
        lines.append(f"| {label} | {row['n_trials']} | " + " | ".join(cells) + " |")
    paper = ["avg " + f"{PAPER_AVG[c]:.1f}" for c in SHAPE_CONTEXTS] + ["—"]
    lines.append("| paper (on-robot avg) | 400 | " + " | ".join(paper) + " |")
    return "\n".join(lines) + "\n"


def trials_to_csv(table: Mapping[str, Any]) -> str:
    lines = ["reasoner_features,context,n,detection,d_h,grasp,avg"]
    for label, row in table["rows"].items():
        for ctx, s in [*row["per_shape"].items(), ("overall", row["overall"])]:
            vals = [
                "" if s.get(k) is None else f"{s[k]:.4f}"
                for k in ("detection", "d_h", "grasp", "avg")
            ]
            lines.append(",".join([label, ctx, str(s["n"]), *vals]))
    return "\n".join(lines) + "\n"


def trials_to_rich(table: Mapping[str, Any]) -> Table:
    from graspaff.metrics import SHAPE_CONTEXTS

    out = Table(title="Table II sweep: avg % (detection %) per shape context")
    out.add_column("reasoner/features", overflow="fold")
    for c in (*SHAPE_CONTEXTS, "overall"):
        out.add_column(c, justify="right", overflow="fold")
    for label, row in table["rows"].items():
        cells = []
        for c in (*SHAPE_CONTEXTS, "overall"):
            s = row["overall"] if c == "overall" else row["per_shape"].get(c)
            if not s or s.get("avg") is None:
                cells.append("—")
            else:
                cells.append(f"{s['avg']:.1f} ({s['detection']:.1f})")
        out.add_row(label, *cells)
    return out


def write_combined_trials(sweep_dir: Path, console: Console | None = None) -> dict[str, Any] | None:
    """Combine the robot-trials results under ``sweep_dir``; None when there are none."""
    results = collect_trials(sweep_dir)
    if not results:
        return None
    from graspaff.figures import table2_figure

    table = combine_trials(results)
    write_atomic(sweep_dir / "combined_robot_trials.json", json.dumps(table, indent=1))
    write_atomic(sweep_dir / "combined_robot_trials.csv", trials_to_csv(table))
    write_atomic(sweep_dir / "combined_robot_trials.md", trials_to_markdown(table))
    table2_figure(table["rows"], sweep_dir / "combined_robot_trials.png")
    if console is not None:
        console.print(trials_to_rich(table))
        console.print(
            f"combined table written to {sweep_dir}/combined_robot_trials.{{json,csv,md,png}}"
        )
    return table


def write_combined(sweep_dir: Path, console: Console | None = None) -> dict[str, Any] | None:
    """Combine the results under ``sweep_dir`` and write them; None when there are none."""
    results = collect(sweep_dir)
    if not results:
        return None
    table = combine(results)
    write_atomic(sweep_dir / "combined.json", json.dumps(table, indent=1))
    write_atomic(sweep_dir / "combined.csv", to_csv(table))
    write_atomic(sweep_dir / "combined.md", to_markdown(table))
    if console is not None:
        console.print(to_rich(table))
        console.print(f"combined table written to {sweep_dir}/combined.{{json,csv,md}}")
    return table


DETECTION_RESULT = "detection.json"
DETECTION_COLUMNS = ("expected", "acceptable", "pair")


def combine_detection(sweep_dir: Path) -> dict[str, Any] | None:
    """{"rows": {"reasoner/features": {"zero_shot": rates, "seen": rates}}} of the sweep's
    ``detection.json`` files (a later job folder wins); None when there are none."""
    rows: dict[str, dict[str, Any]] = {}
    for data in job_results(sweep_dir, DETECTION_RESULT, ("reasoner", "features")):
        row = {
            p: data[p] for p in ("zero_shot", "seen", "ceiling") if isinstance(data.get(p), dict)
        }
        row["job_dir"] = data["job_dir"]
        rows[f"{data['reasoner']}/{data['features']}"] = row
    if not rows:
        return None
    order = {name: i for i, name in enumerate(REASONER_ORDER)}
    labels = sorted(rows, key=lambda s: (order.get(s.split("/")[0], len(order)), s))
    return {"metric": "task detection from true labels, %", "rows": {k: rows[k] for k in labels}}


def detection_to_markdown(table: Mapping[str, Any]) -> str:
    head = [f"{p} {m}" for p in ("zero-shot", "seen") for m in DETECTION_COLUMNS]
    head.append("ceiling expected")
    lines = ["| reasoner/features | " + " | ".join(head) + " |", "|---|" + "---:|" * len(head)]
    for label, row in table["rows"].items():
        cells = [
            f"{row[p][m]:.1f}" if p in row else "—"
            for p in ("zero_shot", "seen")
            for m in DETECTION_COLUMNS
        ]
        cells.append(f"{row['ceiling']['expected']:.1f}" if "ceiling" in row else "—")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_combined_detection(
    sweep_dir: Path, console: Console | None = None
) -> dict[str, Any] | None:
    """Combine the detection results under ``sweep_dir``; None when there are none."""
    table = combine_detection(sweep_dir)
    if table is None:
        return None
    write_atomic(sweep_dir / "combined_detection.json", json.dumps(table, indent=1))
    markdown = detection_to_markdown(table)
    write_atomic(sweep_dir / "combined_detection.md", markdown)
    if console is not None:
        out = Table(title="task detection (true labels): expected / acceptable / pair %")
        out.add_column("reasoner/features", overflow="fold")
        for protocol in ("zero-shot", "seen"):
            out.add_column(protocol, justify="right", overflow="fold")
        for label, row in table["rows"].items():
            cells = [
                " / ".join(f"{row[p][m]:.1f}" for m in DETECTION_COLUMNS) if p in row else "—"
                for p in ("zero_shot", "seen")
            ]
            out.add_row(label, *cells)
        console.print(out)
        console.print(f"combined table written to {sweep_dir}/combined_detection.{{json,md}}")
    return table


def sweep_tasks(sweep_dir: Path, config: DictConfig) -> list[str]:
    """The tasks the sweep's jobs ran, as their saved configs (``.hydra/config.yaml``, one
    level down or two) name them, in job-folder order; the sweep config's task where no job
    saved its config."""
    names: list[str] = []
    saved = [*sweep_dir.glob("*/.hydra/config.yaml"), *sweep_dir.glob("*/*/.hydra/config.yaml")]
    for path in sorted(saved):
        try:
            saved_cfg = OmegaConf.load(path)
        except (OSError, ValueError, yaml.YAMLError, OmegaConfBaseException):
            continue
        task = saved_cfg.get("task") if isinstance(saved_cfg, DictConfig) else None
        name = task.get("name") if isinstance(task, DictConfig) else None
        if isinstance(name, str) and name not in names:
            names.append(name)
    if not names and isinstance(config.get("task"), DictConfig):
        names.append(str(config.task.name))
    return names


class CombineResults(Callback):
    """``hydra.callbacks.combine`` (conf/config.yaml): see the module docstring."""

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        del kwargs
        try:
            sweep_dir = Path(str(config.hydra.sweep.dir))
        except Exception:  # no hydra node: not a multirun we can combine
            return
        if sweep_dir.is_dir():
            from graspaff.cli import wide_console
            from graspaff.plugins import load_registries

            combine_sweep(
                sweep_dir, sweep_tasks(sweep_dir, config), load_registries(), wide_console()
            )


def combine_sweep(
    sweep_dir: Path, tasks: Sequence[str], registries: Registries, console: Console | None = None
) -> dict[str, dict[str, Any] | None]:
    """Each of ``tasks`` that has a ``combine`` method combines the jobs under ``sweep_dir``;
    {task: its combined table (None: no results)}."""
    combined = {}
    for name in tasks:
        task = registries["task"].build(name)
        if isinstance(task, CombinesSweep):
            combined[name] = task.combine(sweep_dir, console)
    return combined
