"""Wall time of the robot experiment (``task=robot_trials``): per trial, and an estimate for the
whole 400-trial experiment on this machine.

Runs ``task.per_class`` trials of a few robot-test classes through the real command (a fresh
run dir, real physics), with ``task.jobs`` local workers, then reads the per-trial timings back:

    .venv/bin/python benchmarks/bench_robot_trials.py --reasoner mln --classes mug,book,ball \
        --per-class 2 --jobs 2

The estimate for 400 trials is ``(16 * setup + 400 * mean_trial) / jobs + warm_up``, where
``setup`` is one knowledge-base fit and scene build per class (16 classes, shared by the
workers) and ``warm_up`` the renderer's first frame, paid once per worker process (the
workers run in parallel).  Other work sharing the cores makes the numbers pessimistic; say so
when quoting.
``--markdown`` prints the figures as the markdown table of ``docs/benchmarks.md`` instead of JSON,
with the date and machine (``--out`` still writes the JSON).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from graspaff.markdown import markdown_table, measured_on


def figures_markdown(figures: dict[str, Any]) -> str:
    """The figures of one run as a markdown table."""
    rows = [
        ("wall time of the run", f"{figures['wall_s']} s"),
        (
            "per trial, mean (median)",
            f"{figures['mean_trial_s']} s ({figures['median_trial_s']} s)",
        ),
        ("setup per class (KB fit, scene)", f"{figures['setup_per_class_s']} s"),
        ("renderer warm-up, once per worker", f"{figures['warm_up_s']} s"),
        ("estimate for the 400-trial experiment", f"{figures['estimate_400_trials_min']} min"),
        *((f"stage `{k}`, mean per trial", f"{v} s") for k, v in figures["mean_stage_s"].items()),
    ]
    head = (
        f"{measured_on()}; `+reasoner={figures['reasoner']}`, {figures['trials']} trials of"
        f" {', '.join(figures['classes'])}, {figures['jobs']} jobs\n\n"
    )
    return head + markdown_table(("figure", "measured"), rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reasoner", default="mln")
    ap.add_argument("--classes", default="mug,book,ball")
    ap.add_argument("--per-class", type=int, default=2)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--compare", default="[l1_logistic,l1_logistic:categorical]")
    ap.add_argument("--out", type=Path, default=None, help="write the figures as JSON here")
    ap.add_argument("--markdown", action="store_true", help="print a markdown table, not JSON")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        run = Path(tmp) / "run"
        cmd = [
            sys.executable,
            "-m",
            "graspaff",
            "task=robot_trials",
            f"+reasoner={args.reasoner}",
            f"task.classes=[{args.classes}]",
            f"task.per_class={args.per_class}",
            f"task.jobs={args.jobs}",
            f"task.compare={args.compare}",
            f"hydra.run.dir={run}",
        ]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, cwd=tmp)
        wall = time.perf_counter() - t0
        doc = json.loads((run / "robot_trials.json").read_text())
    trials = doc["trials"]
    totals = np.array([t["timings_s"]["total"] for t in trials])
    # a unit's setup is its KB fits and scene; a worker's first trial renders its first frame
    first = {t["class"]: t for t in trials if t["unit_setup_s"] > 0}
    setup = [t["unit_setup_s"] for t in first.values()]
    observe = np.array([t["timings_s"].get("observe", 0.0) for t in trials])
    warm_up = float(observe.max() - np.median(observe)) if len(observe) else 0.0
    steady = [t["timings_s"]["total"] for t in trials if t["unit_setup_s"] == 0 or len(trials) == 1]
    per_trial = float(np.mean(steady)) if steady else float(np.mean(totals))
    per_class_setup = float(np.mean(setup)) if setup else 0.0
    jobs = max(1, min(args.jobs, len(first) or 1))
    estimate = (16 * per_class_setup + 400 * per_trial) / max(args.jobs, 1) + warm_up
    stages: dict[str, float] = {}
    for t in trials:
        for k, v in t["timings_s"].items():
            stages[k] = stages.get(k, 0.0) + v / len(trials)
    figures = {
        "reasoner": args.reasoner,
        "classes": args.classes.split(","),
        "trials": len(trials),
        "jobs": jobs,
        "wall_s": round(wall, 1),
        "mean_trial_s": round(per_trial, 2),
        "median_trial_s": round(float(np.median(totals)), 2),
        "setup_per_class_s": round(per_class_setup, 1),
        "warm_up_s": round(warm_up, 1),
        "mean_stage_s": {k: round(v, 3) for k, v in stages.items()},
        "estimate_400_trials_min": round(estimate / 60, 1),
    }
    print(figures_markdown(figures) if args.markdown else json.dumps(figures, indent=1))
    if args.out is not None:
        args.out.write_text(json.dumps(figures, indent=1))


if __name__ == "__main__":
    main()
