"""A naive-Bayes knowledge base as a graspaff plugin.

P(affordance, region | attributes) is proportional to P(affordance, region) times the product,
over the feature set's attributes, of P(value | affordance, region), with add-``alpha``
smoothing.  Soft labels (a score per value) enter as the score-weighted mixture of the value
likelihoods.  ``category_only`` keeps the object category alone: the scene-blind baseline of
the paper's AffordanceNet comparison.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from graspaff.hookspecs import Register, hookimpl
from graspaff.types import GraspAffordance, Labels, World


@dataclass
class NaiveBayesConfig:
    alpha: float = 1.0  # add-alpha smoothing of every count
    category_only: bool = False  # ignore every attribute but the category


class NaiveBayes:
    def __init__(self, config: NaiveBayesConfig) -> None:
        self.config = config

    def fit(
        self, worlds: Sequence[World], attributes: Sequence[str], rng: np.random.Generator
    ) -> None:
        del rng  # deterministic
        self.attributes = ["category"] if self.config.category_only else list(attributes)
        kept = [
            w for w in worlds if w.region.isdigit()
        ]  # drop the data's noisy regions (3-2, -1, 23)
        if not kept:
            raise ValueError("naive_bayes: no world with a region 1-3 to learn from")
        self.affordances = tuple(sorted({w.affordance for w in kept}))
        self.regions = tuple(sorted({int(w.region) for w in kept}))
        self.values = {a: sorted({w.values[a] for w in kept}) for a in self.attributes}
        shape = (len(self.affordances), len(self.regions))
        joint = np.full(shape, self.config.alpha)
        self.likelihood = {
            a: np.full((*shape, len(v)), self.config.alpha) for a, v in self.values.items()
        }
        for w in kept:
            i, j = self.affordances.index(w.affordance), self.regions.index(int(w.region))
            joint[i, j] += 1
            for a in self.attributes:
                self.likelihood[a][i, j, self.values[a].index(w.values[a])] += 1
        for a in self.attributes:
            self.likelihood[a] /= self.likelihood[a].sum(axis=2, keepdims=True)
        self.log_prior = np.log(joint / joint.sum())

    def predict(self, labels: Labels) -> GraspAffordance:
        log_p = self.log_prior.copy()
        for a in self.attributes:
            scores = labels.scores.get(a, {})
            weights = np.array([scores.get(v, 0.0) for v in self.values[a]])
            if weights.sum() > 0:  # an unseen or unobserved value says nothing
                log_p += np.log(self.likelihood[a] @ (weights / weights.sum()))
        p = np.exp(log_p - log_p.max())
        p /= p.sum()
        return GraspAffordance(self.affordances, self.regions, p, p.sum(axis=1))

    def predict_batch(self, labels: Sequence[Labels]) -> list[GraspAffordance]:
        return [self.predict(x) for x in labels]


@hookimpl
def register_semantic_relation(register: Register) -> None:
    register("naive_bayes", NaiveBayes, NaiveBayesConfig)
