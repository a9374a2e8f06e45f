"""``l1_logistic``: a battery of L1-regularised logistic classifiers (Farhadi et al. 2009).

On one-hot attributes (only those of the feature set):

- one binary classifier per affordance (one-vs-rest), giving P(a | x) directly (the marginals
  are the classifiers' own probabilities, not renormalised: an object may afford several
  things);
- for every affordance, one binary classifier per region on the worlds showing that
  affordance, renormalised over the regions: P(r | a, x).  An affordance whose worlds show a
  single region class gets Laplace-smoothed region frequencies instead.

P(a, r | x) = P(a | x) P(r | a, x).  All classifiers are scikit-learn liblinear with the L1
penalty and inverse strength ``C``.  Worlds with a noisy region value train the affordance
classifiers only (see :mod:`graspaff.reasoners.common`).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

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
class L1LogisticConfig:
    """``+reasoner=l1_logistic``.  ``C``: inverse L1 strength (liblinear)."""

    C: float = 1.0
    max_iter: int = 1000


class BinaryModel:
    """A fitted binary L1-logistic classifier, or a constant where one class is absent."""

    def __init__(self, x: FloatArray, y: np.ndarray, c: float, max_iter: int, seed: int) -> None:
        self.constant: float | None = None
        positives = int(y.sum())
        if positives == 0 or positives == len(y):
            self.constant = (positives + 0.5) / (len(y) + 1.0)
            self.model = None
            return
        from sklearn.exceptions import ConvergenceWarning
        from sklearn.linear_model import LogisticRegression

        self.model = LogisticRegression(
            l1_ratio=1.0, solver="liblinear", C=c, max_iter=max_iter, random_state=seed
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            self.model.fit(x, y)

    def proba(self, x: FloatArray) -> FloatArray:
        if self.model is None:
            assert self.constant is not None
            return np.full(x.shape[0], self.constant)
        return np.asarray(self.model.predict_proba(x)[:, 1], dtype=float)


class L1Logistic:
    """The Farhadi et al. classifier battery; see the module docstring."""

    def __init__(self, config: L1LogisticConfig) -> None:
        if not 0 < config.C < float("inf"):
            raise ReasonerError(
                f"l1_logistic: reasoner.C must be a positive number, got {config.C}"
            )
        if config.max_iter < 1:
            raise ReasonerError(
                f"l1_logistic: reasoner.max_iter must be at least 1, got {config.max_iter}"
            )
        self.config = config
        self.encoder: Encoder | None = None
        self.affordances: tuple[str, ...] = ()
        self.regions: tuple[int, ...] = ()
        self._affordance_models: list[BinaryModel] = []
        self._region_models: list[list[BinaryModel] | FloatArray] = []

    def fit(
        self, worlds: Sequence[World], attributes: Sequence[str], rng: np.random.Generator
    ) -> None:
        self.encoder = Encoder.fit(worlds, attributes)
        x = self.encoder.worlds(worlds)
        self.affordances = affordances_of(worlds)
        self.regions = regions_of(worlds)
        seed = int(rng.integers(2**31 - 1))
        c, it = self.config.C, self.config.max_iter
        y_aff = np.array([w.affordance for w in worlds])
        self._affordance_models = [
            BinaryModel(x, (y_aff == a).astype(int), c, it, seed) for a in self.affordances
        ]
        y_reg = np.array([parse_region(w.region) or 0 for w in worlds])
        self._region_models = []
        for a in self.affordances:
            rows = (y_aff == a) & (y_reg > 0)
            present = sorted(set(y_reg[rows].tolist()))
            if len(present) < 2:
                self._region_models.append(smoothed_counts(y_reg[rows].tolist(), self.regions))
                continue
            self._region_models.append(
                [
                    BinaryModel(x[rows], (y_reg[rows] == r).astype(int), c, it, seed)
                    for r in self.regions
                ]
            )

    def predict(self, labels: Labels) -> GraspAffordance:
        return self.predict_batch([labels])[0]

    def predict_batch(self, labels: Sequence[Labels]) -> list[GraspAffordance]:
        if self.encoder is None:
            raise ReasonerError("l1_logistic: predict before fit")
        x = self.encoder.labels(labels)
        p_aff = np.stack([m.proba(x) for m in self._affordance_models], axis=1)
        p_reg = np.zeros((x.shape[0], len(self.affordances), len(self.regions)))
        for i, models in enumerate(self._region_models):
            if isinstance(models, np.ndarray):
                p_reg[:, i, :] = models
            else:
                q = np.stack([m.proba(x) for m in models], axis=1) + 1e-12
                p_reg[:, i, :] = q / q.sum(axis=1, keepdims=True)
        return assemble(self.affordances, self.regions, p_aff, p_reg)
