"""``task=detection``: does a knowledge base pick the task people expect, without a simulator?

The cases are the catalogue's 16 robot-test classes × every location where each is found × its
instances (every material × texture it comes in).  For each case the reasoner is given the
case's attribute values (those of ``cfg.features``) and the stage ``select`` picks the
(affordance, region) pair over the three regions; the case is scored against the catalogue's
shares at that location:

- **expected**: the affordance is the expected task there (the largest share; any of the tied);
- **acceptable**: the affordance has a share of at least 0.2 there;
- **pair**: the affordance is expected and the region is the one the catalogue gives for it.

The worlds are always the embedded catalogue's (``dataset.name`` auto or embedded).  Two
protocols, both reported:

- **zero_shot**: for each class, the KB learns from ``dataset.n_worlds`` worlds generated
  (``dataset.seed``, ``dataset.noise``) from the other 29 classes, so the class is unseen;
- **seen**: one KB learns from ``dataset.n_worlds`` worlds of all 30 classes, generated with
  seed ``dataset.seed + 1`` (other worlds than the zero-shot ones).

Beside the KB's rates, ``ceiling`` gives the expected-task rate of the Bayes rule under the
catalogue's own generator (every class seen, unlimited noise-free worlds): for each case the
affordance with the largest P(a | the feature set's values), then its most probable region.
No KB can exceed it on average, because classes with the same values at the same location
expect different tasks (a glass mug and a glass cup in a dining room).

Labels are the true values (``task.labels=oracle``); the CNN's labels are scored in the robot
experiment (``task=robot_trials``).  Rates are in %, with Wilson 95 %
intervals; ``detection.json`` is written atomically, and a multirun over reasoners and feature
sets ends in one combined table (:mod:`graspaff.sweep`).
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf
from rich.console import Console
from rich.table import Table

from graspaff.catalogue import Catalogue, ObjectClass, instance_weights, load_catalogue
from graspaff.data import embedded_worlds, write_atomic
from graspaff.hookspecs import SemanticRelation
from graspaff.metrics import SHAPE_CONTEXT, SHAPE_CONTEXTS, wilson_interval
from graspaff.registry import ConfigError, RunContext
from graspaff.sweep import write_combined_detection
from graspaff.types import Labels, Selection

RESULT_FILE = "detection.json"
MEASURES = ("expected", "acceptable", "pair")
PROTOCOLS = ("zero_shot", "seen")


@dataclass
class DetectionConfig:
    """``task=detection``.  ``protocols``: which of zero_shot and seen to run; ``labels``: where
    the attribute values come from (``oracle``: the true values, the only source so far)."""

    protocols: list[str] = field(default_factory=lambda: list(PROTOCOLS))
    labels: str = "oracle"


@dataclass(frozen=True)
class Case:
    """One scored case: a class, a location, an instance's material and texture."""

    object_class: str
    location: str
    material: str
    texture: str

    def values(self, catalogue: Catalogue) -> dict[str, str]:
        return catalogue[self.object_class].values(self.location, self.material, self.texture)


def cases_of(cls: ObjectClass) -> list[Case]:
    """Every (location, material, texture) of ``cls``, in catalogue order."""
    return [
        Case(cls.name, loc, m, t)
        for loc, m, t in itertools.product(cls.locations, cls.materials, cls.textures)
    ]


def score_case(cls: ObjectClass, case: Case, selection: Selection | None) -> dict[str, Any]:
    """The case's record: what was picked and the three measures."""
    affordance = selection.affordance if selection is not None else None
    region = selection.region if selection is not None else None
    expected = affordance in cls.expected_at(case.location)
    return {
        "class": case.object_class,
        "location": case.location,
        "material": case.material,
        "texture": case.texture,
        "context": SHAPE_CONTEXT[cls.shape],
        "affordance": affordance,
        "region": region,
        "expected_tasks": list(cls.expected_at(case.location)),
        "expected": expected,
        "acceptable": affordance in cls.acceptable_at(case.location),
        "pair": expected and affordance is not None and region == cls.region_of(affordance),
    }


def bayes_posterior(
    catalogue: Catalogue, values: Mapping[str, str], attributes: Sequence[str]
) -> dict[tuple[str, int], float]:
    """Unnormalised P(affordance, region, the attributes' values) under the catalogue's
    generator without annotator slips (classes uniform, locations uniform per class)."""
    post: dict[tuple[str, int], float] = {}
    for cls in catalogue.values():
        for loc in cls.locations:
            for m, pm in zip(cls.materials, instance_weights(len(cls.materials)), strict=True):
                for t, pt in zip(cls.textures, instance_weights(len(cls.textures)), strict=True):
                    v = cls.values(loc, m, t)
                    if any(v[a] != values[a] for a in attributes):
                        continue
                    w = pm * pt / (len(catalogue) * len(cls.locations))
                    for aff, share in cls.shares_at(loc).items():
                        key = (aff, int(cls.region_of(aff) or 0))
                        post[key] = post.get(key, 0.0) + w * share
    return post


def ceiling(catalogue: Catalogue, attributes: Sequence[str]) -> dict[str, Any]:
    """The Bayes rule's rates on every robot-test case (module docstring)."""
    records = []
    for cls in catalogue.robot_test_classes():
        for case in cases_of(cls):
            post = bayes_posterior(catalogue, case.values(catalogue), attributes)
            marginal: dict[str, float] = {}
            for (aff, _), p in post.items():
                marginal[aff] = marginal.get(aff, 0.0) + p
            aff = max(marginal, key=marginal.__getitem__)
            region = max((r for a, r in post if a == aff), key=lambda r: post[(aff, r)])
            records.append(score_case(cls, case, Selection(aff, region, marginal[aff], False)))
    return rates(records)


def rates(records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Each measure's rate in % with its Wilson 95 % interval, overall and per shape context."""

    def of(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
        out: dict[str, Any] = {"n": len(rows)}
        for m in MEASURES:
            k = sum(bool(r[m]) for r in rows)
            lo, hi = wilson_interval(k, len(rows))
            out[m] = 100.0 * k / len(rows) if rows else float("nan")
            out[f"{m}_ci"] = [100.0 * lo, 100.0 * hi]
        return out

    result = of(records)
    result["per_shape"] = {
        c: of([r for r in records if r["context"] == c])
        for c in SHAPE_CONTEXTS
        if any(r["context"] == c for r in records)
    }
    return result


class DetectionTask:
    """See the module docstring."""

    def __init__(self, config: DetectionConfig) -> None:
        self.config = config

    @staticmethod
    def combine(sweep_dir: Path, console: Console | None) -> dict[str, Any] | None:
        """The sweep's ``detection.json`` files, a row per (reasoner, features):
        :func:`graspaff.sweep.write_combined_detection`."""
        return write_combined_detection(sweep_dir, console)

    def __call__(self, cfg: DictConfig, ctx: RunContext) -> dict[str, Any]:
        protocols = list(self.config.protocols)
        if unknown := [p for p in protocols if p not in PROTOCOLS]:
            raise ConfigError(
                f"task.protocols: unknown {unknown}; expected a list drawn from {list(PROTOCOLS)}"
            )
        if cfg.dataset.path or str(cfg.dataset.name) not in ("auto", "embedded"):
            raise ConfigError(
                "task=detection scores catalogue classes, so it learns from the embedded "
                "catalogue's worlds (the authors' data has no classes): leave dataset.path "
                "unset and dataset.name auto or embedded"
            )
        perception = self.config.labels
        if perception != "oracle":
            raise ConfigError(
                f"task.labels={perception!r} is not supported: expected 'oracle' (the true "
                "values); the CNN's labels on rendered frames are scored by task=robot_trials"
            )
        catalogue = load_catalogue()
        attributes = [str(a) for a in cfg.features.attributes]
        reasoners = ctx.registries["reasoner"]
        reasoners.build(cfg.reasoner)  # fail on a bad reasoner config before any work
        select = ctx.registries["select"].build(cfg.select)
        d = cfg.dataset
        rng_seed = int(cfg.seed)
        robot = catalogue.robot_test_classes()

        def fit(classes: Sequence[str] | None, seed: int) -> SemanticRelation:
            worlds = embedded_worlds(int(d.n_worlds), seed, float(d.noise), classes)
            kb: SemanticRelation = reasoners.build(cfg.reasoner)
            kb.fit(worlds, attributes, np.random.default_rng(rng_seed))
            return kb

        def score(kb: SemanticRelation, classes: Sequence[ObjectClass]) -> list[dict[str, Any]]:
            cases = [case for cls in classes for case in cases_of(cls)]
            labels = [
                Labels.certain({a: case.values(catalogue)[a] for a in attributes}) for case in cases
            ]
            records = []
            for case, ga_r in zip(cases, kb.predict_batch(labels), strict=True):
                picked = select(ga_r, ga_r.regions, None)
                cls = catalogue[case.object_class]
                records.append(
                    score_case(cls, case, picked if isinstance(picked, Selection) else None)
                )
            return records

        result: dict[str, Any] = {
            "reasoner": str(cfg.reasoner.name),
            "reasoner_config": OmegaConf.to_container(cfg.reasoner, resolve=True),
            "features": str(cfg.features.name),
            "attributes": attributes,
            "perception": perception,
            "dataset": {"n_worlds": int(d.n_worlds), "seed": int(d.seed), "noise": float(d.noise)},
            "seed": rng_seed,
        }
        all_records: dict[str, list[dict[str, Any]]] = {}
        if "zero_shot" in protocols:
            records = []
            for cls in robot:
                others = [c for c in catalogue if c != cls.name]
                records += score(fit(others, int(d.seed)), [cls])
            all_records["zero_shot"] = records
        if "seen" in protocols:
            all_records["seen"] = score(fit(None, int(d.seed) + 1), robot)
        for protocol, records in all_records.items():
            result[protocol] = rates(records)
        result["ceiling"] = ceiling(catalogue, attributes)
        result["cases"] = all_records
        write_atomic(Path(ctx.output_dir) / RESULT_FILE, json.dumps(result, indent=1))
        if ctx.console is not None:
            ctx.console.print(table(result))
        return result


def table(result: Mapping[str, Any]) -> Table:
    """The printed table: per protocol and shape context, the three rates and n."""
    t = Table(
        title=f"task detection: {result['reasoner']} on {result['features']} "
        f"({result['perception']} labels)"
    )
    for column in ("protocol", "context", "expected %", "acceptable %", "pair %", "n"):
        t.add_column(column, justify="right", overflow="fold")
    for protocol in (*PROTOCOLS, "ceiling"):
        if protocol not in result:
            continue
        block = result[protocol]
        rows = [*block["per_shape"].items(), ("all", block)]
        for context, r in rows:
            lo, hi = r["expected_ci"]
            t.add_row(
                protocol,
                context,
                f"{r['expected']:.1f} ({lo:.0f}-{hi:.0f})",
                f"{r['acceptable']:.1f}",
                f"{r['pair']:.1f}",
                str(r["n"]),
                style="bold" if context == "all" else None,
            )
    return t
