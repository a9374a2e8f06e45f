"""``task=zero_shot``: paper Table I, affordance reasoning for unseen object signatures.

Protocol, for every seed in ``cfg.seeds``:

1. split the worlds 70/30 by object signature (shape, material, texture, category) with
   :func:`graspaff.data.split_by_signature` (scikit-learn's ``GroupShuffleSplit`` over
   signatures, ``random_state=seed``), so that no test signature appears in training;
2. fit the reasoner on the training worlds, seeing only ``cfg.features.attributes``, with
   ``np.random.default_rng(seed)`` as its rng;
3. score every test world: P(affordance | its attributes) for every affordance the reasoner
   knows;
4. the seed's figure is the mean one-vs-rest ROC AUC over the affordances that are known to the
   reasoner and occur in the test set without being all of it (an affordance never seen in
   training cannot be scored and is left out; how many were is recorded).

The run's figures are the mean and the sample standard deviation (``ddof=1``; 0 for one seed)
over seeds.  Every seed's result is saved as it completes (``zero_shot.progress.json``), so a
rerun in the same output folder with the same setting resumes where it stopped; the final
``zero_shot.json`` and ``zero_shot.csv`` are written atomically.
"""

from __future__ import annotations

import csv
import io
import json
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf
from rich.console import Console
from rich.table import Table

from graspaff.data import resolve_worlds, split_by_signature, write_atomic
from graspaff.hookspecs import SemanticRelation
from graspaff.progress import ProgressLog
from graspaff.reasoners.common import labels_of, mean_affordance_auc
from graspaff.registry import ConfigError, RunContext
from graspaff.sweep import write_combined
from graspaff.types import World

RESULT_FILE = "zero_shot.json"
PROGRESS_FILE = "zero_shot.progress.json"
CSV_FILE = "zero_shot.csv"


@dataclass
class ZeroShotConfig:
    """``task=zero_shot``.  ``test_fraction``: share of the signatures that go to test."""

    test_fraction: float = 0.3
    resume: bool = True


def evaluate_seed(
    make: Callable[[], SemanticRelation],
    worlds: Sequence[World],
    attributes: Sequence[str],
    seed: int,
    test_fraction: float = 0.3,
) -> dict[str, Any]:
    """One seed of the protocol: split, fit, score; returns the seed's record."""
    train_idx, test_idx = split_by_signature(worlds, test_fraction, seed)
    train = [worlds[i] for i in train_idx]
    test = [worlds[i] for i in test_idx]
    reasoner = make()
    t0 = time.perf_counter()
    reasoner.fit(train, attributes, np.random.default_rng(seed))
    t1 = time.perf_counter()
    predictions = reasoner.predict_batch([labels_of(w, attributes) for w in test])
    t2 = time.perf_counter()
    affordances = predictions[0].affordances if predictions else ()
    scores = np.stack([g.p_affordance for g in predictions]) if predictions else np.zeros((0, 0))
    auc, per = mean_affordance_auc([w.affordance for w in test], affordances, scores)
    unseen = sorted({w.affordance for w in test} - set(affordances))
    return {
        "seed": seed,
        "auc": auc,
        "n_train": len(train),
        "n_test": len(test),
        "n_affordances_scored": len(per),
        "unseen_affordances": unseen,
        "per_affordance": per,
        "fit_s": t1 - t0,
        "predict_s": t2 - t1,
    }


def summarise(aucs: Sequence[float]) -> tuple[float, float]:
    """Mean and sample standard deviation (``ddof=1``; 0 for a single value)."""
    values = np.asarray(aucs, dtype=float)
    mean = float(np.mean(values))
    std = float(np.std(values, ddof=1)) if len(values) > 1 else 0.0
    return mean, std


def csv_text(rows: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(
        buf, fieldnames=list(columns), extrasaction="ignore", lineterminator="\n"
    )
    writer.writeheader()
    for row in rows:
        writer.writerow(row)
    return buf.getvalue()


class ZeroShotTask:
    """See the module docstring."""

    def __init__(self, config: ZeroShotConfig) -> None:
        self.config = config

    @staticmethod
    def combine(sweep_dir: Path, console: Console | None) -> dict[str, Any] | None:
        """The sweep's ``zero_shot.json`` files as one table (rows reasoners, columns feature
        sets): :func:`graspaff.sweep.write_combined`."""
        return write_combined(sweep_dir, console)

    def __call__(self, cfg: DictConfig, ctx: RunContext) -> dict[str, Any]:
        if not 0.0 < self.config.test_fraction < 1.0:
            raise ConfigError(
                f"zero_shot: test_fraction must lie in (0, 1), got {self.config.test_fraction}"
            )
        seeds = [int(s) for s in cfg.seeds]
        if not seeds:
            raise ConfigError("zero_shot: seeds is empty; give e.g. seeds=[0,1,2,3,4]")
        attributes = [str(a) for a in cfg.features.attributes]
        ds = cfg.dataset
        worlds, source = resolve_worlds(
            ds.name, ds.path, n_worlds=ds.n_worlds, seed=ds.seed, noise=ds.noise
        )
        implementation = ctx.registries["reasoner"]
        reasoner_node = cfg.reasoner
        implementation.build(reasoner_node)  # fail on a bad reasoner config before any work
        setting = {
            "reasoner": OmegaConf.to_container(reasoner_node, resolve=True),
            "features": attributes,
            "dataset": source,
            "n_worlds": len(worlds),
            "test_fraction": self.config.test_fraction,
        }
        out = Path(ctx.output_dir)
        done = self._load_progress(out / PROGRESS_FILE, setting) if self.config.resume else {}
        records: list[dict[str, Any]] = []
        log = ProgressLog(
            f"zero_shot {reasoner_node.name}/{cfg.features.name}: seeds",
            len(seeds),
            sum(seed in done for seed in seeds),
            every_s=0.0,
        )
        for seed in seeds:
            if seed in done:
                records.append(done[seed])
                continue
            record = evaluate_seed(
                lambda: implementation.build(reasoner_node),
                worlds,
                attributes,
                seed,
                self.config.test_fraction,
            )
            records.append(record)
            done[seed] = record
            write_atomic(
                out / PROGRESS_FILE,
                json.dumps({"setting": setting, "done": [done[s] for s in sorted(done)]}, indent=1),
            )
            log.advance(note=f"seed {seed}, AUC {record['auc']:.3f}")
        mean, std = summarise([r["auc"] for r in records])
        result = {
            "reasoner": str(reasoner_node.name),
            "features": str(cfg.features.name),
            "seeds": seeds,
            "mean_auc": mean,
            "std_auc": std,
            "per_seed": [r["auc"] for r in records],
            "attributes": attributes,
            "dataset": source,
            "n_worlds": len(worlds),
            "test_fraction": self.config.test_fraction,
            "details": records,
        }
        write_atomic(out / RESULT_FILE, json.dumps(result, indent=1))
        columns = [
            "reasoner",
            "features",
            "seed",
            "auc",
            "n_train",
            "n_test",
            "n_affordances_scored",
            "fit_s",
            "predict_s",
        ]
        rows = [
            {"reasoner": result["reasoner"], "features": result["features"], **r} for r in records
        ]
        rows.append(
            {
                "reasoner": result["reasoner"],
                "features": result["features"],
                "seed": "mean",
                "auc": mean,
            }
        )
        rows.append(
            {
                "reasoner": result["reasoner"],
                "features": result["features"],
                "seed": "std",
                "auc": std,
            }
        )
        write_atomic(out / CSV_FILE, csv_text(rows, columns))
        if ctx.console is not None:
            ctx.console.print(self._table(result, records))
        return result

    @staticmethod
    def _load_progress(path: Path, setting: Mapping[str, Any]) -> dict[int, dict[str, Any]]:
        try:
            saved = json.loads(path.read_text())
        except (OSError, ValueError):
            return {}
        if not isinstance(saved, dict) or saved.get("setting") != json.loads(json.dumps(setting)):
            return {}
        return {int(r["seed"]): r for r in saved.get("done", []) if isinstance(r, dict)}

    @staticmethod
    def _table(result: Mapping[str, Any], records: Sequence[Mapping[str, Any]]) -> Table:
        table = Table(
            title=f"zero-shot ROC AUC: {result['reasoner']} on {result['features']} "
            f"({result['dataset']})"
        )
        for column in ("seed", "AUC", "train", "test", "affordances", "fit s"):
            table.add_column(column, justify="right", overflow="fold")
        for r in records:
            table.add_row(
                str(r["seed"]),
                f"{r['auc']:.3f}",
                str(r["n_train"]),
                str(r["n_test"]),
                str(r["n_affordances_scored"]),
                f"{r['fit_s']:.2f}",
            )
        table.add_row(
            "mean ± std",
            f"{result['mean_auc']:.3f} ± {result['std_auc']:.3f}",
            "",
            "",
            "",
            "",
            style="bold",
        )
        return table
