"""``selectGrasp`` (paper section 4.4): the region that best serves the requested affordance.

When no affordance is requested, ``pick`` says how the task is chosen:

- ``task`` (default): the task is the affordance with the largest marginal P(a | evidence)
  (the detected task), and the grasp is its best available region, argmax_r P(a, r);
- ``pair``: the most probable (affordance, region) pair over the available regions.

The two differ when an affordance is likely but the regions that serve it differ between the
objects the evidence fits (a pouring grasp is the handle of a mug, the body of a cup, the neck
of a bottle): its probability is split over regions, and ``pair`` then prefers a less likely
task whose region is consistent.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from graspaff.registry import ConfigError
from graspaff.types import GraspAffordance, NoResult, Selection

PICKS = ("task", "pair")


@dataclass
class BestConfig:
    """``select=best``.  ``min_probability``: refuse pairs less likely than this; ``pick``:
    ``task`` or ``pair`` (module docstring)."""

    min_probability: float = 0.0
    pick: str = "task"


class BestRegion:
    """Arg-max of GA_r over the regions the perception stage found."""

    def __init__(self, config: BestConfig) -> None:
        if config.pick not in PICKS:
            raise ConfigError(f"select.pick: {config.pick!r}; expected one of {list(PICKS)}")
        if not 0.0 <= config.min_probability <= 1.0:
            raise ConfigError(
                f"select.min_probability: {config.min_probability}; expected a number from 0 to 1"
            )
        self.config = config

    def __call__(
        self, ga_r: GraspAffordance, available: Sequence[int], affordance: str | None
    ) -> Selection | NoResult:
        columns = [j for j, r in enumerate(ga_r.regions) if r in set(available)]
        if not columns:
            return NoResult(
                "selectGrasp",
                "no_region",
                f"regions found {sorted(available)}, known to the KB {list(ga_r.regions)}",
            )
        if affordance is not None:
            if affordance not in ga_r.affordances:
                return NoResult(
                    "selectGrasp",
                    "unknown_affordance",
                    f"{affordance!r}; the KB knows {', '.join(ga_r.affordances)}",
                )
            rows = [ga_r.affordances.index(affordance)]
        elif self.config.pick == "task":
            rows = [int(np.argmax(ga_r.p_affordance))]
        else:
            rows = list(range(len(ga_r.affordances)))
        sub = ga_r.p[np.ix_(rows, columns)]
        i, j = np.unravel_index(int(np.argmax(sub)), sub.shape)
        p = float(sub[i, j])
        if p < self.config.min_probability:
            return NoResult("selectGrasp", "improbable", f"best pair has p={p:.3f}")
        return Selection(
            ga_r.affordances[rows[i]], ga_r.regions[columns[j]], p, affordance is not None
        )
