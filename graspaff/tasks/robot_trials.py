"""``task=robot_trials``: the paper's robot experiment (Table II) in simulation.

``graspaff task=robot_trials +reasoner=mln`` runs Algorithm 1 ``task.per_class`` times (25)
on each of the 16 robot-test classes (400 trials), set in the kitchen, dining room and office
(:mod:`graspaff.trials.plan`), with a knowledge base that never saw the trial's class
(:mod:`graspaff.trials.runner`).  It reports, per shape context, affordance detection %, the
chosen region's d_h, grasp success % and their average beside the paper's numbers
(:mod:`graspaff.trials.aggregate`), and writes into the run dir:

* ``trials/<class>-<scene>-<k>.json`` (and ``.png``, the scene figure) per trial, atomically;
  a re-run with the same ``hydra.run.dir`` (or ``task.dir``) skips the valid ones and runs
  again the missing, corrupt or stale ones;
* ``robot_trials.json`` (``per_shape``, ``overall``, ``trials``, ...), ``robot_trials.csv``
  (one row per trial), ``robot_trials_table.csv`` and ``.md`` (the per-shape table);
* ``fig5_weights.png`` (GA_r averaged per shape context) and ``table2.png`` (the results).

Trials run in ``task.jobs`` local processes (joblib), one object class per task; at cluster
scale, shards (``task.shard=i task.num_shards=n``) run as a Hydra multirun through the
submitit launcher and :meth:`RobotTrialsTask.combine` (called by
:class:`graspaff.sweep.CombineResults`) merges them.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from graspaff.catalogue import load_catalogue
from graspaff.data import write_atomic
from graspaff.figures import fig5_weights, table2_figure
from graspaff.files import remove_stale_temporaries
from graspaff.metrics import SHAPE_CONTEXT
from graspaff.progress import ProgressLog
from graspaff.registry import ConfigError, RunContext
from graspaff.sweep import write_combined_trials
from graspaff.trials.aggregate import (
    PAPER_AVG,
    PAPER_DETECTION,
    aggregate,
    compare_rich,
    compare_summary,
    table_csv,
    to_markdown,
    to_rich,
    trials_csv,
)
from graspaff.trials.plan import TrialSpec, plan_trials, shard
from graspaff.trials.runner import Unit, run_unit, uses_embedded
from graspaff.trials.store import TrialStore, fingerprint

RESULT_NAME = "robot_trials.json"


@dataclass
class RobotTrialsConfig:
    """``task=robot_trials`` (paper Table II).

    ``per_class`` trials of each robot-test class (``classes``: a subset; empty: all 16), spread
    over ``scenes`` where the class is found; ``jobs`` local worker processes; shard ``shard`` of
    ``num_shards`` (cluster runs); ``dir``: where the per-trial files go (None: the run dir's
    ``trials/``); ``compare``: extra KBs scored on the same perceived labels, as
    ``REASONER[:FEATURES]`` (detection and d_h only); ``figures``: a scene figure per trial with
    the ``top`` GA_r labels; ``protocol``: ``zero_shot`` (each class's KB learns from the other
    classes' worlds) or ``seen`` (one KB learns from worlds of every class, generator seed
    ``dataset.seed + 1``).
    """

    per_class: int = 25  # trials per object class
    protocol: str = "zero_shot"  # zero_shot or seen
    classes: list[str] = field(default_factory=list)  # robot-test classes (empty: all 16)
    scenes: list[str] = field(default_factory=lambda: ["kitchen", "dining_room", "office"])
    jobs: int = 2  # local worker processes
    shard: int = 0  # this run's shard of num_shards
    num_shards: int = 1
    dir: str | None = None  # per-trial files (null: the run dir's trials/)
    compare: list[str] = field(default_factory=lambda: ["l1_logistic", "l1_logistic:categorical"])
    figures: bool = True  # a scene figure per trial
    top: int = 3  # GA_r labels drawn per scene figure


def _units(
    cfg: DictConfig,
    settings: RobotTrialsConfig,
    todo: Sequence[TrialSpec],
    trials_dir: Path,
    out: Path,
    fp: str,
) -> list[Unit]:
    plain = OmegaConf.to_container(cfg, resolve=True)
    assert isinstance(plain, dict)
    by_class: dict[str, list[TrialSpec]] = {}
    for spec in todo:
        by_class.setdefault(spec.object_class, []).append(spec)
    return [
        Unit(
            {str(k): v for k, v in plain.items()},
            settings,
            name,
            specs,
            str(trials_dir),
            str(out),
            fp,
        )
        for name, specs in by_class.items()
    ]


def _run_parallel(units: Sequence[Unit], jobs: int) -> Iterator[list[dict[str, Any]]]:
    from joblib import Parallel, delayed, parallel_config

    with parallel_config(backend="loky", inner_max_num_threads=1):
        parallel = Parallel(n_jobs=jobs, return_as="generator_unordered")
        yield from parallel(delayed(run_unit)(u) for u in units)


def kb_note(cfg: DictConfig, protocol: str) -> str:
    if uses_embedded(cfg) and protocol == "seen":
        return "embedded catalogue, seen protocol: one KB fitted on worlds of every class"
    if uses_embedded(cfg):
        return "embedded catalogue: one KB per class, fitted on worlds of every other class"
    return (
        "authors' data: it has no class identity, so the KB learns from all of it "
        "(no class held out)"
    )


def summary_doc(
    cfg: DictConfig,
    settings: RobotTrialsConfig,
    records: Sequence[dict[str, Any]],
    complete: bool,
    extra: dict[str, Any],
) -> dict[str, Any]:
    table = aggregate(records)
    compare = {name: compare_summary(records, name) for name in settings.compare}
    return {
        "per_shape": table["per_shape"],
        "overall": table["overall"],
        "per_class": table["per_class"],
        "failures": table["failures"],
        "causes": table["causes"],
        "recovered": table["recovered"],
        "compare": compare,
        "paper": {"detection": dict(PAPER_DETECTION), "avg": dict(PAPER_AVG)},
        "shape_context_of": dict(SHAPE_CONTEXT),
        "reasoner": str(cfg.reasoner.name),
        "features": str(cfg.features.name),
        "kb": kb_note(cfg, settings.protocol),
        "protocol": settings.protocol,
        "oracle": sorted({str(o) for r in records for o in r.get("oracle", [])}),
        "shard": settings.shard,
        "num_shards": settings.num_shards,
        "complete": complete,
        **extra,
        "trials": list(records),
    }


class RobotTrialsTask:
    def __init__(self, config: RobotTrialsConfig) -> None:
        self.config = config

    @staticmethod
    def combine(sweep_dir: Path, console: Console | None) -> dict[str, Any] | None:
        """The sweep's ``robot_trials.json`` files (shards merged), a row per (reasoner,
        features): :func:`graspaff.sweep.write_combined_trials`."""
        return write_combined_trials(sweep_dir, console)

    def __call__(self, cfg: DictConfig, ctx: RunContext) -> dict[str, Any]:
        t = self.config
        if t.protocol not in ("zero_shot", "seen"):
            raise ConfigError(f"task.protocol={t.protocol!r}: expected zero_shot or seen")
        t_start = time.perf_counter()
        specs = shard(
            plan_trials(
                load_catalogue(),
                t.per_class,
                classes=list(t.classes),
                scenes=list(t.scenes),
                seed=int(cfg.seed),
            ),
            t.shard,
            t.num_shards,
        )
        trials_dir = Path(t.dir).expanduser() if t.dir else ctx.output_dir / "trials"
        fp = fingerprint(cfg, t.compare, t.protocol)
        store = TrialStore(trials_dir, fp)
        if trials_dir.is_dir():
            remove_stale_temporaries(trials_dir)  # left by a run killed mid-write
        scan = store.scan(specs)
        console = ctx.console
        if console is not None:
            console.print(
                f"[bold]robot trials[/]: {len(specs)} trials ({len(scan.done)} already done) with "
                f"KB {cfg.reasoner.name} on features {cfg.features.name}; "
                f"{kb_note(cfg, t.protocol)}"
            )
            for trial_id, why in scan.invalid.items():
                console.print(
                    f"[yellow]trial file {trial_id}.json is invalid ({why}): running it again[/]"
                )
        todo = [s for s in specs if s.id not in scan.done]
        units = _units(cfg, t, todo, trials_dir, ctx.output_dir, fp)
        fresh: dict[str, dict[str, Any]] = {}
        extra: dict[str, Any] = {
            "trials_dir": str(trials_dir),
            "fingerprint": fp,
            "invalid_on_resume": scan.invalid,
        }
        jobs = max(1, min(t.jobs, len(units)))
        try:
            with Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                console=console,
                transient=True,
                disable=console is None,
            ) as progress:
                bar = progress.add_task("trials", total=len(specs), completed=len(scan.done))
                log = ProgressLog(
                    "trials",
                    len(specs),
                    len(scan.done),
                    enabled=console is None or not console.is_terminal,
                )

                def done(record: dict[str, Any]) -> None:
                    fresh[record["id"]] = record
                    progress.update(bar, advance=1, description=f"trials ({record['id']})")
                    log.advance(note=str(record["id"]))

                if jobs == 1:
                    for unit in units:
                        run_unit(unit, ctx.registries, done)
                else:
                    for records in _run_parallel(units, jobs):
                        for record in records:
                            done(record)
        except KeyboardInterrupt:
            # every trial on disk, those of the classes still in progress included
            on_disk = store.scan(specs).done
            partial = [r for s in specs if (r := on_disk.get(s.id) or fresh.get(s.id))]
            self.write(cfg, ctx, partial, False, extra)
            if console is not None:
                console.print(f"[red]interrupted[/]: {len(partial)} trials on disk in {trials_dir}")
            raise
        records = [scan.done.get(s.id) or fresh[s.id] for s in specs]
        extra["wall_s"] = time.perf_counter() - t_start
        extra["jobs"] = jobs
        doc = self.write(cfg, ctx, records, True, extra)
        if console is not None:
            truth = ", ".join(doc["oracle"]) or "none"
            console.print(
                to_rich(
                    doc,
                    f"Table II (simulated), KB {doc['reasoner']}, features {doc['features']}, "
                    f"simulator truth used: {truth}",
                )
            )
            if (cmp := compare_rich(doc)) is not None:
                console.print(cmp)
            if doc["failures"]:
                console.print("failures: " + json.dumps(doc["failures"]))
                console.print("by cause: " + json.dumps(doc["causes"]))
            console.print("recovered by retries: " + json.dumps(doc["recovered"]))
            console.print(
                f"{len(records)} trials in {extra['wall_s']:.0f} s; written to {ctx.output_dir}"
            )
        return doc

    def write(
        self,
        cfg: DictConfig,
        ctx: RunContext,
        records: Sequence[dict[str, Any]],
        complete: bool,
        extra: dict[str, Any],
    ) -> dict[str, Any]:
        doc = summary_doc(cfg, self.config, records, complete, extra)
        out = ctx.output_dir
        write_atomic(out / RESULT_NAME, json.dumps(doc, indent=1, default=float))
        write_atomic(out / "robot_trials.csv", trials_csv(records))
        write_atomic(out / "robot_trials_table.csv", table_csv(doc))
        write_atomic(out / "robot_trials_table.md", to_markdown(doc))
        if records:
            fig5_weights(records, out / "fig5_weights.png")
            table2_figure({doc["reasoner"] + "/" + doc["features"]: doc}, out / "table2.png")
        return doc
