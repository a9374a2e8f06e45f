"""``selectGrasp`` (paper section 4.4): the region that best serves the requested affordance,
or the most probable (affordance, region) pair when none is requested."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from graspaff.types import GraspAffordance, NoResult, Selection


@dataclass
class BestConfig:
    """``select=best``.  ``min_probability``: refuse pairs less likely than this."""

    min_probability: float = 0.0


class BestRegion:
    """Arg-max of GA_r over the regions the perception stage found."""

    def __init__(self, config: BestConfig) -> None:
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
