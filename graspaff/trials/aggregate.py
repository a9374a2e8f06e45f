"""Table II from trial records, as the paper reports it, beside the paper's numbers.

Per record: ``detection`` (bool: the expected task), ``acceptable`` and ``pair`` (bools),
``d_h`` (float in [0, 1]; a trial that chose no region counts 1.0), ``grasp`` (bool; None
where the run did not execute, e.g. ``send=dry_run``).  Per shape context, in %:

- ``detection = 100 * mean(detection)``; ``acceptable`` and ``pair`` likewise;
- ``grasp``: the paper's, over the executed trials whose task was detected;
  ``grasp_all``: over every executed trial;
- ``avg = mean(detection, grasp)``: the paper's average of its two on-robot columns;
- ``d_h = mean(d_h)``;
- ``<measure>_ci``: 95 % intervals, Wilson's for the rates and a bootstrap (2,000 resamples,
  seed 0) for d_h.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from rich.table import Table

from graspaff.metrics import SHAPE_CONTEXTS, wilson_interval

#: Ardón et al. 2019, Table II: affordance detection % and the on-robot average % per context.
PAPER_DETECTION: Mapping[str, float] = {
    "cubic": 88.5,
    "cylindrical": 87.4,
    "irregular": 88.6,
    "spherical": 90.5,
}
PAPER_AVG: Mapping[str, float] = {
    "cubic": 95.2,
    "cylindrical": 91.6,
    "irregular": 82.6,
    "spherical": 95.8,
}
CSV_COLUMNS = (
    "id",
    "class",
    "shape_context",
    "scene",
    "seed",
    "affordance",
    "region",
    "detection",
    "d_h",
    "grasp",
    "stage",
    "reason",
    "total_s",
)


def _mean(values: Sequence[float]) -> float | None:
    return float(np.mean(values)) if values else None


RATES = ("detection", "acceptable", "pair", "grasp", "grasp_all")


def _rate(flags: Sequence[bool]) -> tuple[float | None, list[float] | None]:
    if not flags:
        return None, None
    lo, hi = wilson_interval(sum(flags), len(flags))
    return 100.0 * sum(flags) / len(flags), [100.0 * lo, 100.0 * hi]


def bootstrap_interval(values: Sequence[float], n: int = 2000, seed: int = 0) -> list[float]:
    """95 % percentile bootstrap interval of the mean of ``values``."""
    x = np.asarray(values, dtype=float)
    means = x[np.random.default_rng(seed).integers(len(x), size=(n, len(x)))].mean(axis=1)
    return [float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))]


def summarise(records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The module docstring's figures of ``records``, with ``n`` (trials), ``n_grasp``
    (executed) and ``n_detected_grasp`` (executed with the task detected); None where no
    record has the value."""
    executed = [r for r in records if r.get("grasp") is not None]
    flags = {
        "detection": [bool(r["detection"]) for r in records],
        "acceptable": [bool(r.get("acceptable")) for r in records],
        "pair": [bool(r.get("pair")) for r in records],
        "grasp": [bool(r["grasp"]) for r in executed if r["detection"]],
        "grasp_all": [bool(r["grasp"]) for r in executed],
    }
    out: dict[str, Any] = {}
    for name in RATES:
        out[name], out[f"{name}_ci"] = _rate(flags[name])
    dh = [float(r["d_h"]) for r in records if r.get("d_h") is not None]
    out["d_h"] = _mean(dh)
    out["d_h_ci"] = bootstrap_interval(dh) if dh else None
    parts = [v for v in (out["detection"], out["grasp"]) if v is not None]
    out["avg"] = _mean(parts) if len(parts) == 2 else None
    out["n"] = len(records)
    out["n_grasp"] = len(executed)
    out["n_detected_grasp"] = len(flags["grasp"])
    return out


def aggregate(records: Iterable[Mapping[str, Any]]) -> dict[str, Any]:
    """``{"per_shape": {context: summary}, "overall": summary, "per_class": {...},
    "failures": {stage: {reason: count}}, "causes": {cause: count}, "recovered": {...}}``
    (:func:`failure_causes`, :func:`recovered`); contexts with no trial are left out."""
    records = list(records)
    per_shape = {}
    for ctx in SHAPE_CONTEXTS:
        mine = [r for r in records if r["shape_context"] == ctx]
        if mine:
            per_shape[ctx] = summarise(mine)
    per_class = {
        name: summarise([r for r in records if r["class"] == name])
        for name in sorted({str(r["class"]) for r in records})
    }
    failures: dict[str, dict[str, int]] = {}
    for r in records:
        f = r.get("failure")
        if f:
            by = failures.setdefault(str(f.get("stage", "?")), {})
            by[str(f.get("reason", "?"))] = by.get(str(f.get("reason", "?")), 0) + 1
    return {
        "per_shape": per_shape,
        "overall": summarise(records),
        "per_class": per_class,
        "failures": failures,
        "causes": failure_causes(records),
        "recovered": recovered(records),
    }


#: the part of the pipeline a failure is put down to, by stage (and, for a grasp that held the
#: wrong region or a region too far from the true one, by reason)
CAUSE_OF_STAGE = {
    "imageToLabels": "perception",
    "regionsFromCloud": "region",
    "semanticRelation": "region",
    "selectGrasp": "region",
    "extractGraspPose": "pose",
    "sendToRobot": "execution",
}
REGION_REASONS = ("wrong_region", "region_off")


def failure_causes(records: Iterable[Mapping[str, Any]]) -> dict[str, int]:
    """Failed trials by cause: ``perception``, ``region`` (no region, or the grasp held another
    region or one too far from the true one), ``pose`` (no grasp pose) and ``execution``
    (unreachable, collision, missed, slipped, ...)."""
    out = {"perception": 0, "region": 0, "pose": 0, "execution": 0, "other": 0}
    for r in records:
        f = r.get("failure")
        if not f:
            continue
        reason = str(f.get("reason", ""))
        cause = "region" if reason in REGION_REASONS else CAUSE_OF_STAGE.get(str(f.get("stage")))
        out[cause or "other"] += 1
    return out


def recovered(records: Iterable[Mapping[str, Any]]) -> dict[str, int]:
    """How the pipeline's retries served: trials that executed more than one grasp, trials
    whose last try was on another region than ``selectGrasp``'s first, and those of each that
    held."""
    out = {"retried": 0, "retried_held": 0, "next_region": 0, "next_region_held": 0}
    for r in records:
        executed = [t for t in r.get("tries", []) if t.get("stage") == "sendToRobot"]
        moved = [t for t in executed if t.get("reason") != "unreachable"]
        selected = r.get("selected") or {}
        other = r.get("chosen_region") is not None and selected.get("region") != r["chosen_region"]
        if len(moved) > 1:
            out["retried"] += 1
            out["retried_held"] += bool(r.get("grasp"))
        if other:
            out["next_region"] += 1
            out["next_region_held"] += bool(r.get("grasp"))
    return out


def compare_summary(records: Sequence[Mapping[str, Any]], name: str) -> dict[str, Any]:
    """Detection % and mean d_h per shape context of the comparison KB ``name`` (scored on
    the same perceived labels and regions; no grasp is executed for it)."""
    out: dict[str, Any] = {}
    for ctx in (*SHAPE_CONTEXTS, "overall"):
        mine = [
            r["compare"][name]
            for r in records
            if name in r.get("compare", {}) and (ctx == "overall" or r["shape_context"] == ctx)
        ]
        if mine:
            out[ctx] = {"n": len(mine)}
            for measure in ("detection", "acceptable", "pair"):
                rate, ci = _rate([bool(c.get(measure)) for c in mine])
                out[ctx][measure], out[ctx][f"{measure}_ci"] = rate, ci
            out[ctx]["d_h"] = _mean([float(c["d_h"]) for c in mine if c.get("d_h") is not None])
    return out


def _pct(v: float | None) -> str:
    return "—" if v is None else f"{v:.1f}"


def _dh(v: float | None) -> str:
    return "—" if v is None else f"{v:.3f}"


def rows(table: Mapping[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    """(context, summary) rows: the shape contexts present, then ``overall``."""
    return [*table["per_shape"].items(), ("overall", table["overall"])]


def _ci(s: Mapping[str, Any], key: str) -> str:
    ci = s.get(f"{key}_ci")
    return "" if ci is None else f" ({ci[0]:.0f}-{ci[1]:.0f})"


def to_rich(table: Mapping[str, Any], title: str = "Table II (simulated)") -> Table:
    """Per shape context: ours beside the paper's numbers.  ``grasp`` is over the trials whose
    task was detected and ``avg`` the mean of detection and grasp, as in the paper."""
    out = Table(title=title)
    columns = ("context", "n", "detect. %", "(paper)", "grasp %", "avg %", "(paper)")
    for col in (*columns, "grasp all %", "accept. %", "pair %", "d_h"):
        out.add_column(col, justify="left" if col == "context" else "right", overflow="fold")
    for ctx, s in rows(table):
        out.add_row(
            ctx,
            str(s["n"]),
            _pct(s["detection"]) + _ci(s, "detection"),
            _pct(PAPER_DETECTION.get(ctx)),
            _pct(s["grasp"]) + _ci(s, "grasp"),
            _pct(s["avg"]),
            _pct(PAPER_AVG.get(ctx)),
            _pct(s.get("grasp_all")),
            _pct(s.get("acceptable")),
            _pct(s.get("pair")),
            _dh(s["d_h"]),
        )
    return out


def compare_rich(table: Mapping[str, Any]) -> Table | None:
    """Detection % / d_h per shape context of the run's KB and of each comparison KB, all on
    the same perceived labels and regions (None without comparisons)."""
    compare = table.get("compare") or {}
    if not compare:
        return None
    out = Table(title="same labels, other KBs: detection % / d_h")
    out.add_column("context", overflow="fold")
    out.add_column(str(table.get("reasoner", "run")), justify="right", overflow="fold")
    for name in compare:
        out.add_column(name, justify="right", overflow="fold")
    for ctx, s in rows(table):
        cells = [f"{_pct(s['detection'])} / {_dh(s['d_h'])}"]
        for name in compare:
            c = compare[name].get(ctx, {})
            cells.append(f"{_pct(c.get('detection'))} / {_dh(c.get('d_h'))}")
        out.add_row(ctx, *cells)
    return out


def to_markdown(table: Mapping[str, Any]) -> str:
    lines = [
        "| shape context | n | detection % | paper detection % | grasp % (detected) | avg % "
        "| paper avg % | grasp % (all) | acceptable % | pair % | d_h |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for ctx, s in rows(table):
        lines.append(
            f"| {ctx} | {s['n']} | {_pct(s['detection'])}{_ci(s, 'detection')} | "
            f"{_pct(PAPER_DETECTION.get(ctx))} | {_pct(s['grasp'])}{_ci(s, 'grasp')} | "
            f"{_pct(s['avg'])} | {_pct(PAPER_AVG.get(ctx))} | {_pct(s.get('grasp_all'))} | "
            f"{_pct(s.get('acceptable'))} | {_pct(s.get('pair'))} | {_dh(s['d_h'])} |"
        )
    return "\n".join(lines) + "\n"


def trials_csv(records: Sequence[Mapping[str, Any]]) -> str:
    """One row per trial (:data:`CSV_COLUMNS`)."""

    def cell(v: Any) -> str:
        if v is None:
            return ""
        if isinstance(v, float):
            return f"{v:.4f}"
        text = str(v)
        return f'"{text}"' if "," in text else text

    lines = [",".join(CSV_COLUMNS)]
    for r in records:
        sel = r.get("selected") or {}
        fail = r.get("failure") or {}
        values = [
            r["id"],
            r["class"],
            r["shape_context"],
            r["scene"],
            r["seed"],
            sel.get("affordance"),
            sel.get("region"),
            bool(r["detection"]),
            r["d_h"],
            r["grasp"],
            fail.get("stage"),
            fail.get("reason") or (r.get("result") or {}).get("reason"),
            (r.get("timings_s") or {}).get("total"),
        ]
        lines.append(",".join(cell(v) for v in values))
    return "\n".join(lines) + "\n"


def table_csv(table: Mapping[str, Any]) -> str:
    """The per-shape table as CSV, with the paper's numbers."""
    lines = [
        "shape_context,n,detection,paper_detection,d_h,grasp,avg,paper_avg,"
        "grasp_all,acceptable,pair"
    ]

    def f(v: float | None, digits: int = 2) -> str:
        return "" if v is None else f"{v:.{digits}f}"

    for ctx, s in rows(table):
        lines.append(
            ",".join(
                [
                    ctx,
                    str(s["n"]),
                    f(s["detection"]),
                    f(PAPER_DETECTION.get(ctx)),
                    f(s["d_h"], 4),
                    f(s["grasp"]),
                    f(s["avg"]),
                    f(PAPER_AVG.get(ctx)),
                    f(s.get("grasp_all")),
                    f(s.get("acceptable")),
                    f(s.get("pair")),
                ]
            )
        )
    return "\n".join(lines) + "\n"
