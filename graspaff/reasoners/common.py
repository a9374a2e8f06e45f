"""What every reasoner shares: the attribute encoding, the region classes, GA_r assembly.

Regions.  The authors' data holds four worlds whose grasp region is not one of 1, 2, 3
(``3-2`` twice, ``23`` once, ``-1`` once).  graspaff keeps exactly three region classes, 1-3:
a world with any other region value still teaches the reasoner its affordance, but it is left
out of everything that learns about regions (see :func:`parse_region`).  No reasoner ever
predicts a region outside 1-3.

Attributes.  A reasoner sees only the attributes of its feature set.  Observed labels are
encoded as per-attribute score vectors normalised to sum to one (a certain label is one-hot);
a value the training worlds never showed, or an attribute not observed, contributes nothing.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from graspaff.registry import GraspaffError
from graspaff.types import GraspAffordance, Labels, World

FloatArray = np.ndarray

#: The grasp-region classes every reasoner predicts.
REGION_CLASSES: tuple[int, ...] = (1, 2, 3)


class ReasonerError(GraspaffError):
    """A reasoner was used wrongly (predict before fit, no worlds, ...)."""


class UnknownAttributeValue(GraspaffError, ValueError):
    """An attribute value outside the vocabulary the reasoner was fitted on."""

    def __init__(self, attribute: str, value: str, vocabulary: Sequence[str]) -> None:
        self.attribute, self.value, self.vocabulary = attribute, value, tuple(vocabulary)
        super().__init__(
            f"unknown {attribute} {value!r}; the {attribute} values known are: "
            f"{', '.join(self.vocabulary)}"
        )


def parse_region(value: str) -> int | None:
    """The region class of a dataset's region string, or None for a noisy value.

    ``"1"``, ``"2"``, ``"3"`` map to 1-3; ``"3-2"``, ``"23"``, ``"-1"`` and anything else map to
    None (ambiguous or invalid answers: used for the affordance, not for the region).
    """
    v = value.strip()
    return int(v) if v in ("1", "2", "3") else None


def labels_of(world: World, attributes: Sequence[str]) -> Labels:
    """Certain labels of ``world``'s values of ``attributes`` (what a test query observes)."""
    return Labels.certain({a: world.values[a] for a in attributes})


@dataclass(frozen=True)
class Encoder:
    """One-hot attribute encoding over the vocabulary seen in training."""

    attributes: tuple[str, ...]
    vocabulary: Mapping[str, tuple[str, ...]]

    @classmethod
    def fit(cls, worlds: Sequence[World], attributes: Sequence[str]) -> Encoder:
        if not worlds:
            raise ReasonerError("cannot fit a reasoner on no worlds")
        if not attributes:
            raise ReasonerError("a feature set needs at least one attribute")
        vocab = {a: tuple(sorted({w.values[a] for w in worlds})) for a in attributes}
        return cls(tuple(attributes), vocab)

    @property
    def columns(self) -> list[tuple[str, str]]:
        """(attribute, value) of every column."""
        return [(a, v) for a in self.attributes for v in self.vocabulary[a]]

    @property
    def width(self) -> int:
        return sum(len(self.vocabulary[a]) for a in self.attributes)

    def offsets(self) -> dict[str, int]:
        out, off = {}, 0
        for a in self.attributes:
            out[a] = off
            off += len(self.vocabulary[a])
        return out

    def worlds(self, worlds: Sequence[World]) -> FloatArray:
        return self.labels([labels_of(w, self.attributes) for w in worlds])

    def labels(self, labels: Sequence[Labels]) -> FloatArray:
        """Score matrix ``(len(labels), width)``; each attribute's block sums to 1 or 0."""
        x = np.zeros((len(labels), self.width))
        offsets = self.offsets()
        for i, lab in enumerate(labels):
            for a in self.attributes:
                scores = lab.scores.get(a)
                if not scores:
                    continue
                vocab = self.vocabulary[a]
                block = np.array([max(float(scores.get(v, 0.0)), 0.0) for v in vocab])
                total = block.sum()
                if total > 0:
                    x[i, offsets[a] : offsets[a] + len(vocab)] = block / total
        return x

    def check(self, values: Mapping[str, str]) -> None:
        """Raise :class:`UnknownAttributeValue` for a value outside the vocabulary."""
        for a, v in values.items():
            if a in self.vocabulary and v not in self.vocabulary[a]:
                raise UnknownAttributeValue(a, v, self.vocabulary[a])


def affordances_of(worlds: Sequence[World]) -> tuple[str, ...]:
    return tuple(sorted({w.affordance for w in worlds}))


def regions_of(worlds: Sequence[World]) -> tuple[int, ...]:
    """The clean region classes present in ``worlds`` (all three when none is)."""
    seen = sorted({r for w in worlds if (r := parse_region(w.region)) is not None})
    return tuple(seen) or REGION_CLASSES


def assemble(
    affordances: tuple[str, ...],
    regions: tuple[int, ...],
    p_affordance: FloatArray,
    p_region_given: FloatArray,
) -> list[GraspAffordance]:
    """GA_r for a batch from P(a | x) ``(n, A)`` and P(r | a, x) ``(n, A, R)``."""
    p_affordance = np.clip(p_affordance, 0.0, 1.0)
    joint = np.clip(p_affordance[:, :, None] * p_region_given, 0.0, 1.0)
    return [
        GraspAffordance(affordances, regions, joint[i], p_affordance[i])
        for i in range(p_affordance.shape[0])
    ]


def mean_affordance_auc(
    truth: Sequence[str], affordances: Sequence[str], scores: FloatArray
) -> tuple[float, dict[str, float]]:
    """Mean one-vs-rest ROC AUC of ``scores`` ``(n, len(affordances))`` against ``truth``.

    Only affordances with at least one positive and one negative world count; returns the
    mean (NaN when none counts) and the AUC of each that did.  (The zero-shot metric; the
    ``mln`` reasoner's inner cross-validation uses it too.)
    """
    from sklearn.metrics import roc_auc_score

    y = np.asarray(truth)
    per: dict[str, float] = {}
    for k, a in enumerate(affordances):
        positive = y == a
        if positive.any() and not positive.all():
            per[a] = float(roc_auc_score(positive, scores[:, k]))
    return (float(np.mean(list(per.values()))) if per else float("nan")), per


def smoothed_counts(
    values: Sequence[int], classes: Sequence[int], alpha: float = 1.0
) -> FloatArray:
    """Laplace-smoothed class frequencies."""
    counts = np.array([sum(1 for v in values if v == c) for c in classes], dtype=float) + alpha
    return counts / counts.sum()
