"""``decision_tree``: the previous knowledge base (Ardón et al. 2018), as decision trees.

On one-hot attributes (only those of the feature set):

- an affordance tree: P(a | x) is the class distribution in x's leaf;
- a region tree on the attributes plus the one-hot affordance: P(r | a, x), learnt on the
  worlds with a clean region (1-3).

P(a, r | x) = P(a | x) P(r | a, x).  scikit-learn's CART; its random tie-breaking among equally
good splits is seeded from the ``rng`` given to ``fit``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from sklearn.tree import DecisionTreeClassifier

from graspaff.reasoners.common import (
    Encoder,
    FloatArray,
    ReasonerError,
    affordances_of,
    assemble,
    parse_region,
    regions_of,
    smoothed_counts,
)
from graspaff.types import GraspAffordance, Labels, World


@dataclass
class DecisionTreeConfig:
    """``+reasoner=decision_tree``: CART settings shared by both trees."""

    criterion: str = "gini"  # gini | entropy | log_loss
    max_depth: int | None = None
    min_samples_leaf: int = 1


class DecisionTree:
    """See the module docstring."""

    def __init__(self, config: DecisionTreeConfig) -> None:
        if config.criterion not in ("gini", "entropy", "log_loss"):
            raise ReasonerError(
                f"decision_tree: reasoner.criterion must be gini, entropy or log_loss, "
                f"got {config.criterion!r}"
            )
        if config.max_depth is not None and config.max_depth < 1:
            raise ReasonerError(
                "decision_tree: reasoner.max_depth must be at least 1 or null, "
                f"got {config.max_depth}"
            )
        if config.min_samples_leaf < 1:
            raise ReasonerError(
                f"decision_tree: reasoner.min_samples_leaf must be at least 1, "
                f"got {config.min_samples_leaf}"
            )
        self.config = config
        self.encoder: Encoder | None = None
        self.affordances: tuple[str, ...] = ()
        self.regions: tuple[int, ...] = ()
        self._aff_tree: DecisionTreeClassifier | None = None
        self._reg_tree: DecisionTreeClassifier | None = None
        self._reg_prior: FloatArray = np.zeros(0)

    def _tree(self, seed: int) -> DecisionTreeClassifier:
        from sklearn.tree import DecisionTreeClassifier

        c = self.config
        return DecisionTreeClassifier(
            criterion=c.criterion,
            max_depth=c.max_depth,
            min_samples_leaf=c.min_samples_leaf,
            random_state=seed,
        )

    def fit(
        self, worlds: Sequence[World], attributes: Sequence[str], rng: np.random.Generator
    ) -> None:
        self.encoder = Encoder.fit(worlds, attributes)
        self.affordances = affordances_of(worlds)
        self.regions = regions_of(worlds)
        x = self.encoder.worlds(worlds)
        y = np.array([self.affordances.index(w.affordance) for w in worlds])
        self._aff_tree = self._tree(int(rng.integers(2**31 - 1))).fit(x, y)
        clean = [(i, r) for i, w in enumerate(worlds) if (r := parse_region(w.region)) is not None]
        self._reg_prior = smoothed_counts([r for _, r in clean], self.regions)
        self._reg_tree = None
        if len({r for _, r in clean}) >= 2:
            rows = np.array([i for i, _ in clean])
            xr = np.hstack([x[rows], np.eye(len(self.affordances))[y[rows]]])
            yr = np.array([self.regions.index(r) for _, r in clean])
            self._reg_tree = self._tree(int(rng.integers(2**31 - 1))).fit(xr, yr)

    def predict(self, labels: Labels) -> GraspAffordance:
        return self.predict_batch([labels])[0]

    def predict_batch(self, labels: Sequence[Labels]) -> list[GraspAffordance]:
        if self.encoder is None or self._aff_tree is None:
            raise ReasonerError("decision_tree: predict before fit")
        x = self.encoder.labels(labels)
        n, n_aff, n_reg = x.shape[0], len(self.affordances), len(self.regions)
        p_aff = np.zeros((n, n_aff))
        p_aff[:, self._aff_tree.classes_] = self._aff_tree.predict_proba(x)
        if self._reg_tree is None:
            p_reg = np.broadcast_to(self._reg_prior, (n, n_aff, n_reg)).copy()
        else:
            xr = np.hstack([np.repeat(x, n_aff, axis=0), np.tile(np.eye(n_aff), (n, 1))])
            q = np.zeros((n * n_aff, n_reg))
            q[:, self._reg_tree.classes_] = self._reg_tree.predict_proba(xr)
            p_reg = q.reshape(n, n_aff, n_reg)
        return assemble(self.affordances, self.regions, p_aff, p_reg)
