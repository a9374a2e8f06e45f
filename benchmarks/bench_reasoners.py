"""Benchmark of the four semanticRelation reasoners (prints its figures; not a timed test).

- fit time on all worlds (all+location), one-query latency and a 1,000-query batch;
- the zero-shot ROC AUC table of paper Table I (seeds 0-4, visual / categorical /
  all+location) on the authors' data (``../shared/datasets/ardon2019``, when present) and on the
  embedded catalogue's worlds (1,000 worlds, generator seed 0, noise 0.1).

    .venv/bin/python benchmarks/bench_reasoners.py [--json OUT.json] [--quick] [--markdown]

``--markdown`` prints only the markdown tables of ``docs/benchmarks.md`` (timings and AUCs), with
the date and machine.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

import graspaff.builtin
from graspaff.data import embedded_worlds, read_worlds
from graspaff.markdown import markdown_table, measured_on
from graspaff.plugins import get_plugin_manager, load_registries
from graspaff.reasoners.common import labels_of
from graspaff.tasks.zero_shot import evaluate_seed, summarise
from graspaff.types import ATTRIBUTES, Labels, World

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "datasets" / "ardon2019"
#: row name -> (registered reasoner, config overrides)
VARIANTS: dict[str, tuple[str, dict[str, Any]]] = {
    "mln": ("mln", {}),
    "mln, σ by inner CV (AUC)": ("mln", {"sigma_grid": [0.5, 1.0, 2.0, 4.0, 16.0]}),
    "svm_kb": ("svm_kb", {}),
    "decision_tree": ("decision_tree", {}),
    "l1_logistic": ("l1_logistic", {}),
}
REASONERS = ("mln", "svm_kb", "decision_tree", "l1_logistic")
FEATURES = {
    "visual": ("shape", "material", "texture"),
    "categorical": ("category",),
    "all_location": ATTRIBUTES,
}
#: the issue's scikit-learn figures on the same splits (one-hot attributes, liblinear C=1)
REFERENCE = {
    "scikit-learn OvR L1-LR (issue)": (0.679, 0.647, 0.693),
    "scikit-learn decision tree (issue)": (0.599, 0.638, 0.619),
}
PAPER = {  # paper Table I (3,280 worlds)
    "mln": (0.75, 0.79, 0.84),
    "svm_kb": (0.73, 0.77, 0.82),
    "decision_tree": (0.72, 0.75, 0.79),
    "l1_logistic": (0.70, 0.74, 0.77),
}


def timings(registries: Any, name: str, worlds: Sequence[World], repeats: int) -> dict[str, float]:
    impl = registries["reasoner"].get(name)
    fit_s = []
    reasoner = None
    for r in range(repeats):
        reasoner = impl.build()
        t0 = time.perf_counter()
        reasoner.fit(worlds, list(ATTRIBUTES), np.random.default_rng(r))
        fit_s.append(time.perf_counter() - t0)
    assert reasoner is not None
    labels = [labels_of(worlds[i % len(worlds)], ATTRIBUTES) for i in range(1000)]
    one = []
    for lab in labels[:50]:
        t0 = time.perf_counter()
        reasoner.predict(lab)
        one.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    reasoner.predict_batch(labels)
    batch = time.perf_counter() - t0
    # scored labels (a perception stage's output): two values of shape and of material
    vocab = {a: sorted({w.values[a] for w in worlds}) for a in ("shape", "material")}
    soft = [
        Labels(
            {
                **lab.scores,
                **{
                    a: {vocab[a][i % len(vocab[a])]: 0.7, vocab[a][(i + 1) % len(vocab[a])]: 0.3}
                    for a in vocab
                },
            }
        )
        for i, lab in enumerate(labels)
    ]
    t0 = time.perf_counter()
    reasoner.predict_batch(soft)
    soft_batch = time.perf_counter() - t0
    return {
        "fit_s": float(np.median(fit_s)),
        "predict_one_ms": 1e3 * float(np.median(one)),
        "predict_1000_s": batch,
        "predict_1000_soft_s": soft_batch,
    }


def auc_table(
    registries: Any, worlds: Sequence[World], seeds: Sequence[int], verbose: bool = True
) -> dict[str, Any]:
    table: dict[str, Any] = {}
    for row, (name, overrides) in VARIANTS.items():
        for fs, attributes in FEATURES.items():
            make = partial(registries["reasoner"].build, name, **overrides)
            records = [evaluate_seed(make, worlds, attributes, s) for s in seeds]
            aucs = [r["auc"] for r in records]
            mean, std = summarise(aucs)
            table.setdefault(row, {})[fs] = {
                "mean_auc": mean,
                "std_auc": std,
                "per_seed": aucs,
                "fit_s": float(np.mean([r["fit_s"] for r in records])),
            }
            if verbose:
                print(f"  {row:26s} {fs:13s} {mean:.3f} ± {std:.3f}", flush=True)
    return table


def markdown(table: dict[str, Any], paper: bool) -> str:
    head = (
        "| reasoner | " + " | ".join(FEATURES) + " |" + (" paper (v / c / a+l) |" if paper else "")
    )
    lines = [head, "|---|" + "---|" * (len(FEATURES) + int(paper))]
    for row, (name, _) in VARIANTS.items():
        cells = [
            f"{table[row][fs]['mean_auc']:.3f} ± {table[row][fs]['std_auc']:.3f}" for fs in FEATURES
        ]
        extra = [" / ".join(f"{v:.2f}" for v in PAPER[name])] if paper else []
        lines.append(f"| {row} | " + " | ".join(cells + extra) + " |")
    if paper:
        for row, figures in REFERENCE.items():
            cells = [f"{v:.3f}" for v in figures]
            lines.append(f"| {row} | " + " | ".join([*cells, ""]) + " |")
    return "\n".join(lines)


def timings_markdown(timings: dict[str, dict[str, float]]) -> str:
    rows = [
        (
            name,
            f"{t['fit_s']:.2f} s",
            f"{t['predict_one_ms']:.2f} ms",
            f"{t['predict_1000_s']:.2f} s",
            f"{t['predict_1000_soft_s']:.2f} s",
        )
        for name, t in timings.items()
    ]
    header = ("reasoner", "fit", "one query", "1,000 queries", "1,000 scored queries")
    return markdown_table(header, rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="also write the figures here")
    parser.add_argument("--quick", action="store_true", help="seed 0 only, one fit repeat")
    parser.add_argument("--timings-only", action="store_true", help="skip the AUC tables")
    parser.add_argument("--markdown", action="store_true", help="print only the markdown tables")
    args = parser.parse_args()
    say = (lambda *_: None) if args.markdown else print
    say_table = print if args.markdown else (lambda *_: None)
    say_table(measured_on())
    seeds = [0] if args.quick else [0, 1, 2, 3, 4]
    registries = load_registries(get_plugin_manager([graspaff.builtin], entry_points=False))
    datasets = {}
    if SHARED.exists():
        datasets["ardon2019"] = read_worlds(SHARED / "data.txt")
    datasets["embedded"] = embedded_worlds(1000, seed=0, noise=0.1)
    out: dict[str, Any] = {"seeds": seeds, "timings": {}, "zero_shot": {}}
    for ds, worlds in datasets.items():
        say(f"timings on {ds} ({len(worlds)} worlds, all+location):")
        out["timings"][ds] = {}
        for name in REASONERS:
            t = timings(registries, name, worlds, 1 if args.quick else 3)
            out["timings"][ds][name] = t
            say(
                f"  {name:14s} fit {t['fit_s']:.3f} s   one query {t['predict_one_ms']:.2f} ms"
                f"   1,000 queries {t['predict_1000_s']:.3f} s"
                f"   1,000 scored {t['predict_1000_soft_s']:.3f} s"
            )
        say_table(f"\nTimings on {ds} ({len(worlds)} worlds, all+location features):\n")
        say_table(timings_markdown(out["timings"][ds]))
    for ds, worlds in datasets.items() if not args.timings_only else ():
        say(f"zero-shot ROC AUC on {ds}, seeds {seeds}:")
        say_table(f"\nZero-shot ROC AUC on {ds}, seeds {seeds}:\n")
        out["zero_shot"][ds] = auc_table(registries, worlds, seeds, verbose=not args.markdown)
        print(markdown(out["zero_shot"][ds], paper=ds == "ardon2019"))
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
