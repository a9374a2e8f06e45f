"""``task=query``: ask the knowledge base about one object (paper Table III).

``graspaff task=query +reasoner=mln task.shape=cylinder task.material=glass
task.texture=smooth task.category=crockery task.location=kitchen`` fits the reasoner on the
run's dataset (only the attributes of ``features``), and prints the (affordance, region,
probability) list, most probable first, with the marginal P(affordance) and, where the reasoner
gives one, an explanation (for ``mln``: the formulas that contributed most).  ``query.json`` in
the run folder holds the same, written atomically.

An attribute left ``null`` is not observed.  A value may carry scores, as a perception stage's
labels do: ``'task.shape="cylinder:0.7,cone:0.3"'`` (quoted for Hydra); the reasoner then gets
those scores (for ``mln``/``svm_kb``: soft evidence, see :mod:`graspaff.reasoners.mln`).  A
value outside the dataset's vocabulary fails with
:class:`graspaff.reasoners.common.UnknownAttributeValue`, which lists the known values.
An observed attribute that is not in the feature set is reported and ignored.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig
from rich.table import Table

from graspaff.data import resolve_worlds, write_atomic
from graspaff.reasoners.common import UnknownAttributeValue
from graspaff.registry import ConfigError, RunContext
from graspaff.types import ATTRIBUTES, GraspAffordance, Labels, World

RESULT_FILE = "query.json"


@dataclass
class QueryTaskConfig:
    """``task=query``: the attributes given by hand (null: not observed) and the rows printed."""

    shape: str | None = "cylinder"
    material: str | None = "glass"
    texture: str | None = "smooth"
    category: str | None = "crockery"
    location: str | None = "kitchen"
    top_k: int = 10  # (affordance, region) rows printed and written


def query_evidence(query: QueryTaskConfig) -> dict[str, str]:
    """The observed attributes of a query (those not null)."""
    given = {a: getattr(query, a) for a in ATTRIBUTES}
    return {a: str(v) for a, v in given.items() if v is not None}


def parse_scores(attribute: str, text: str) -> dict[str, float]:
    """``"cube"`` → ``{"cube": 1.0}``; ``"cube:0.7,sphere:0.3"`` → those scores."""
    if ":" not in text:
        return {text.strip(): 1.0}
    scores: dict[str, float] = {}
    for part in text.split(","):
        value, _, score = part.partition(":")
        try:
            p = float(score)
        except ValueError:
            p = -1.0
        if not value.strip() or not p >= 0:
            raise ConfigError(
                f"task.{attribute}: expected 'value' or 'value:score,value:score' with scores "
                f">= 0, got {text!r}"
            )
        scores[value.strip()] = p
    if not sum(scores.values()) > 0:
        raise ConfigError(f"task.{attribute}: the scores of {text!r} are all zero")
    return scores


def check_vocabulary(evidence: Mapping[str, str], worlds: Sequence[World]) -> None:
    """Raise :class:`UnknownAttributeValue` for a value no world shows."""
    for attribute, text in evidence.items():
        vocabulary = sorted({w.values[attribute] for w in worlds})
        for value in parse_scores(attribute, text):
            if value not in vocabulary:
                raise UnknownAttributeValue(attribute, value, vocabulary)


def result_of(ga: GraspAffordance, top_k: int) -> dict[str, Any]:
    ranked = ga.ranked()
    return {
        "ranked": [{"affordance": a, "region": r, "p": p} for a, r, p in ranked[:top_k]],
        "n_pairs": len(ranked),
        "affordances": dict(sorted(ga.affordance_marginals().items(), key=lambda kv: -kv[1])),
        "explanation": [{"formula": f, "contribution": c} for f, c in ga.explanation],
    }


class QueryTask:
    """See the module docstring."""

    def __init__(self, config: QueryTaskConfig) -> None:
        self.config = config

    def __call__(self, cfg: DictConfig, ctx: RunContext) -> dict[str, Any]:
        top_k = self.config.top_k
        if top_k < 1:
            raise ConfigError(f"task.top_k must be at least 1, got {top_k}")
        attributes = [str(a) for a in cfg.features.attributes]
        evidence = query_evidence(self.config)
        ds = cfg.dataset
        worlds, source = resolve_worlds(
            ds.name, ds.path, n_worlds=ds.n_worlds, seed=ds.seed, noise=ds.noise
        )
        check_vocabulary(evidence, worlds)
        used = {a: v for a, v in evidence.items() if a in attributes}
        ignored = sorted(set(evidence) - set(used))
        reasoner = ctx.registries["reasoner"].build(cfg.reasoner)
        reasoner.fit(worlds, attributes, np.random.default_rng(int(cfg.seed)))
        scores = {a: parse_scores(a, v) for a, v in used.items()}
        ga: GraspAffordance = reasoner.predict(Labels(scores))
        shown: dict[str, Any] = {
            a: next(iter(sc)) if len(sc) == 1 else sc for a, sc in scores.items()
        }
        result = {
            "reasoner": str(cfg.reasoner.name),
            "features": str(cfg.features.name),
            "evidence": shown,
            "ignored": ignored,
            "dataset": source,
            "n_worlds": len(worlds),
            **result_of(ga, top_k),
        }
        write_atomic(Path(ctx.output_dir) / RESULT_FILE, json.dumps(result, indent=1))
        if ctx.console is not None:
            self._print(ctx.console, result)
        return result

    @staticmethod
    def _print(console: Any, result: Mapping[str, Any]) -> None:
        seen = (
            ", ".join(
                f"{a}={v}"
                if isinstance(v, str)
                else f"{a}=" + "/".join(f"{u}:{p:g}" for u, p in v.items())
                for a, v in result["evidence"].items()
            )
            or "(nothing observed)"
        )
        table = Table(title=f"GA_r from {result['reasoner']} ({result['features']}): {seen}")
        for column, justify in (
            ("#", "right"),
            ("affordance", "left"),
            ("region", "right"),
            ("P(a, r)", "right"),
            ("P(a)", "right"),
        ):
            table.add_column(column, justify=justify, overflow="fold")  # type: ignore[arg-type]
        marginals = result["affordances"]
        for i, row in enumerate(result["ranked"], start=1):
            table.add_row(
                str(i),
                row["affordance"],
                str(row["region"]),
                f"{row['p']:.3f}",
                f"{marginals[row['affordance']]:.3f}",
            )
        console.print(table)
        if result["ignored"]:
            console.print(f"not in the feature set, ignored: {', '.join(result['ignored'])}")
        if result["explanation"]:
            why = Table(title="explanation: formulas that contributed most")
            why.add_column("contribution", justify="right", overflow="fold")
            why.add_column("formula", overflow="fold")
            for item in result["explanation"]:
                why.add_row(f"{item['contribution']:+.3f}", item["formula"])
            console.print(why)
        console.print(f"data: {result['dataset']} ({result['n_worlds']} worlds)")
