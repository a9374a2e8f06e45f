"""``task=pipeline`` (the main job): Algorithm 1 once, in a simulated scene.

``graspaff +reasoner=mln +scene=office`` builds the scene with a catalogue object (``object=``
or drawn from ``seed``), takes the head-camera frame, and runs imageToLabels →
regionsFromCloud → semanticRelation → selectGrasp (``affordance=`` or the most probable pair) →
extractGraspPose → sendToRobot.  It prints the labels, the top (affordance, region, p) list, the
chosen grasp and the outcome, and writes ``run.json`` and ``scene.png`` into the run dir.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from typing import Any

from omegaconf import DictConfig
from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn
from rich.table import Table

from graspaff.config import tries_config
from graspaff.data import write_atomic
from graspaff.figures import scene_figure
from graspaff.pipeline import (
    Outcome,
    build_scene,
    build_stages,
    fit_kb,
    robot_and_ik,
    run_algorithm1,
)
from graspaff.registry import RunContext


@dataclass
class PipelineConfig:
    """``task=pipeline``."""

    top: int = 5  # rows of GA_r printed and drawn in scene.png
    figure: bool = True  # write scene.png


class PipelineTask:
    def __init__(self, config: PipelineConfig) -> None:
        self.config = config

    def __call__(self, cfg: DictConfig, ctx: RunContext) -> dict[str, Any]:
        reg = ctx.registries
        timings: dict[str, float] = {}
        t_start = time.perf_counter()
        with Progress(
            SpinnerColumn(),
            TextColumn("{task.description}"),
            TimeElapsedColumn(),
            console=ctx.console,
            transient=True,
        ) as progress:
            step = progress.add_task("building stages", total=None)

            def on_stage(name: str) -> None:
                progress.update(step, description=name)

            stages = build_stages(cfg, reg, ctx.output_dir)
            on_stage(f"fitting the {cfg.reasoner.name} knowledge base")
            t0 = time.perf_counter()
            kb, source, n_worlds = fit_kb(cfg, reg)
            timings["fit_kb"] = time.perf_counter() - t0
            on_stage(f"building scene {cfg.scene.name}")
            t0 = time.perf_counter()
            scene = build_scene(reg, cfg.scene, *robot_and_ik(cfg, reg))
            env = scene.initialize(int(cfg.seed), cfg.object)
            timings["scene"] = time.perf_counter() - t0
            outcome = run_algorithm1(env, stages, kb, cfg.affordance, on_stage, tries_config(cfg))
        timings.update(outcome.timings_s)
        timings["total"] = time.perf_counter() - t_start
        outcome.timings_s = timings
        record = outcome.as_dict()
        truth = env.truth()
        record["scene"] = cfg.scene.name
        record["object"] = truth.object
        record["kb"] = {"reasoner": cfg.reasoner.name, "source": source, "n_worlds": n_worlds}
        if self.config.figure and outcome.frame is not None:
            scene_figure(
                outcome.frame,
                ctx.output_dir / "scene.png",
                outcome.regions,
                outcome.ga_r,
                outcome.selection,
                top=self.config.top,
                title=f"{record['object']} in the {record['scene']}",
                outcome=(
                    "grasped"
                    if outcome.success
                    else f"{record['result'].get('stage', 'sendToRobot')}: {outcome.reason}"
                ),
                pose=outcome.pose,
            )
        write_atomic(ctx.output_dir / "run.json", json.dumps(record, indent=2, default=float))
        if ctx.console is not None:
            self.report(ctx, outcome, record)
        return record

    def report(self, ctx: RunContext, outcome: Outcome, record: dict[str, Any]) -> None:
        console = ctx.console
        console.print(
            f"[bold]{record['scene']}[/]: {record['object']} "
            f"(KB {record['kb']['reasoner']} on {record['kb']['source']}; simulator truth "
            f"used: {', '.join(record['oracle']) or 'none'})"
        )
        if record["labels"]:
            labels = Table(title="imageToLabels")
            labels.add_column("attribute", overflow="fold")
            labels.add_column("value", overflow="fold")
            labels.add_column("score", justify="right", overflow="fold")
            for attribute, entry in record["labels"].items():
                labels.add_row(attribute, entry["value"], f"{entry['scores'][entry['value']]:.2f}")
            console.print(labels)
        if outcome.ga_r is not None:
            table = Table(title="GA_r: most probable (affordance, region)")
            for column in ("affordance", "region", "p"):
                table.add_column(
                    column, justify="right" if column == "p" else "left", overflow="fold"
                )
            for affordance, region, p in outcome.ga_r.ranked()[: self.config.top]:
                table.add_row(affordance, str(region), f"{p:.3f}")
            console.print(table)
        if outcome.selection is not None:
            s = outcome.selection
            console.print(
                f"selected: {s.affordance} with region {s.region} (p={s.probability:.3f})"
            )
        verdict = "[green]success[/]" if outcome.success else f"[red]failure[/] ({outcome.reason})"
        console.print(f"outcome: {verdict}; run written to {ctx.output_dir}")
