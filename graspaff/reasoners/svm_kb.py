"""``svm_kb``: attribute scores from a ranking SVM feeding an MLN knowledge base (Zhu et al. 2014).

What is done here, concretely:

1. A linear ranking SVM scores every affordance for an object: joint features
   ``φ(x, a) = [x ⊗ e_a, e_a]`` over the one-hot attributes ``x`` of the feature set, and
   pairwise constraints ``w·φ(x_i, a_i) > w·φ(x_i, b)`` for every training world ``i`` and every
   other affordance ``b`` (scikit-learn ``LinearSVC`` on the difference vectors, hinge loss,
   no intercept, ``C``).  ``s(x, a) = w·φ(x, a)``.
2. The SVM's ranking enters the MLN as hard evidence: ``svmRank(cluster,affordance,rank!)``
   says in which rank bucket (``top1``, ``top2``, ``top3``, ``top6``, ``rest``) the SVM put each
   affordance.  The KB adds ``svmRank(?c,?a,+?k) ^ hasAffordance(?c,?a)`` (one weight per
   bucket, shared by all affordances: how far to trust the SVM's rank) to the ``mln``
   reasoner's formula set, and learns everything together by BPLL with the Gaussian prior.
3. So that the KB learns how reliable the SVM is on *unseen* signatures, the ranks of the
   training worlds come from SVMs fitted on the other folds (``folds``-fold cross-fitting
   grouped by object signature); queries get the ranks of the SVM fitted on all training worlds.

Inference is the ``mln`` reasoner's exact enumeration with the SVM evidence added; the prior
(and its optional cross-validated choice) and the soft evidence of scored labels are the ``mln``
reasoner's (the SVM ranks the expected one-hot vector of scored labels).

How this relates to Zhu et al.  There, ranking SVMs score attributes *from images* and the scores
are the MLN KB's evidence.  Table I here has no images: the attributes are given (certain
labels), so that pipeline alone would reduce to the ``mln`` KB with hard evidence, exactly.  What
carries over is the structure "a discriminative ranking SVM's scores feed the KB as evidence,
and the KB learns how far to trust them": here the SVM ranks the affordances from the
attributes.  With scored labels from a perception stage the attribute scores also enter the KB
as soft evidence, as in Zhu et al.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from graspaff.reasoners.common import Encoder, FloatArray, ReasonerError, affordances_of
from graspaff.reasoners.mln import OBJECT, MLNConfig, MLNReasoner
from graspaff.types import Labels, World

BUCKETS: tuple[tuple[str, int], ...] = (("top1", 1), ("top2", 2), ("top3", 3), ("top6", 6))
REST = "rest"


@dataclass
class SVMKBConfig(MLNConfig):
    """``+reasoner=svm_kb``: the ``mln`` settings plus the ranking SVM's."""

    C: float = 0.1  # inverse regularisation of the ranking SVM
    folds: int = 5  # cross-fitting folds (grouped by signature) for the training ranks
    svm_max_iter: int = 5000


def bucket(rank: int) -> str:
    """The rank bucket of a 1-based rank."""
    for name, limit in BUCKETS:
        if rank <= limit:
            return name
    return REST


class RankingSVM:
    """A linear pairwise ranking SVM over affordances (see the module docstring)."""

    def __init__(self, c: float, max_iter: int, seed: int) -> None:
        self.c, self.max_iter, self.seed = c, max_iter, seed
        self.encoder: Encoder | None = None
        self.affordances: tuple[str, ...] = ()
        self.w: FloatArray = np.zeros(0)

    def _phi(self, x: FloatArray) -> FloatArray:
        """``(n, A, (width + 1) * A)`` joint features."""
        n, a = x.shape[0], len(self.affordances)
        xb = np.hstack([x, np.ones((n, 1))])
        eye = np.eye(a)
        return np.einsum("nd,ab->nabd", xb, eye).reshape(n, a, a * xb.shape[1])

    def fit(
        self, worlds: Sequence[World], attributes: Sequence[str], affordances: Sequence[str]
    ) -> RankingSVM:
        self.encoder = Encoder.fit(worlds, attributes)
        self.affordances = tuple(affordances)
        x = self.encoder.worlds(worlds)
        phi = self._phi(x)
        y = np.array([self.affordances.index(w.affordance) for w in worlds])
        n, a = len(worlds), len(self.affordances)
        if a < 2:
            self.w = np.zeros(phi.shape[2])
            return self
        others = np.array([[b for b in range(a) if b != y[i]] for i in range(n)])
        diffs = (phi[np.arange(n), y][:, None, :] - phi[np.arange(n)[:, None], others]).reshape(
            -1, phi.shape[2]
        )
        rng = np.random.default_rng(self.seed)
        sign = np.where(rng.random(len(diffs)) < 0.5, 1.0, -1.0)
        from sklearn.exceptions import ConvergenceWarning
        from sklearn.svm import LinearSVC

        svm = LinearSVC(
            C=self.c, fit_intercept=False, max_iter=self.max_iter, random_state=self.seed
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            svm.fit(diffs * sign[:, None], sign.astype(int))
        self.w = np.asarray(svm.coef_[0], dtype=float)
        return self

    def scores(self, x: FloatArray) -> FloatArray:
        """``(n, A)`` ranking scores for encoded attributes."""
        return self._phi(x) @ self.w

    def ranks(self, x: FloatArray) -> np.ndarray:
        """``(n, A)`` 1-based rank of every affordance (1 = best)."""
        order = np.argsort(-self.scores(x), axis=1, kind="stable")
        ranks = np.empty_like(order)
        rows = np.arange(x.shape[0])[:, None]
        ranks[rows, order] = np.arange(1, order.shape[1] + 1)[None, :]
        return ranks


class SVMKB(MLNReasoner):
    """See the module docstring."""

    name = "svm_kb"
    config: SVMKBConfig

    def __init__(self, config: SVMKBConfig) -> None:
        if config.folds < 2:
            raise ReasonerError(f"svm_kb: folds must be at least 2, got {config.folds}")
        if not 0 < config.C < float("inf"):
            raise ReasonerError(f"svm_kb: reasoner.C must be a positive number, got {config.C}")
        super().__init__(config)
        self.svm: RankingSVM | None = None
        self._train_ranks: np.ndarray = np.zeros((0, 0), dtype=int)
        self._seed = 0

    def fit(
        self, worlds: Sequence[World], attributes: Sequence[str], rng: np.random.Generator
    ) -> None:
        self._seed = int(rng.integers(2**31 - 1))
        super().fit(worlds, attributes, rng)

    def _before_fit(self, worlds: Sequence[World]) -> None:
        c = self.config
        affordances = affordances_of(worlds)
        self.svm = RankingSVM(c.C, c.svm_max_iter, self._seed).fit(
            worlds, self.attributes, affordances
        )
        # cross-fitted ranks for the training worlds, folds grouped by signature
        signatures = sorted({w.signature() for w in worlds})
        fold_of_sig = dict(
            zip(
                signatures,
                np.random.default_rng(self._seed).permutation(len(signatures)) % c.folds,
                strict=True,
            )
        )
        fold = np.array([fold_of_sig[w.signature()] for w in worlds])
        ranks = np.zeros((len(worlds), len(affordances)), dtype=int)
        for k in range(c.folds):
            test = np.flatnonzero(fold == k)
            train = np.flatnonzero(fold != k)
            if len(test) == 0:
                continue
            if len(train) == 0:
                ranks[test] = self.svm.ranks(self.svm.encoder.worlds([worlds[i] for i in test]))  # type: ignore[union-attr]
                continue
            sub = [worlds[i] for i in train]
            model = RankingSVM(c.C, c.svm_max_iter, self._seed + k + 1)
            model.fit(sub, self.attributes, affordances)
            assert model.encoder is not None
            ranks[test] = model.ranks(model.encoder.worlds([worlds[i] for i in test]))
        self._train_ranks = ranks

    def _extra_declarations(self) -> list[str]:
        names = ", ".join([*(name for name, _ in BUCKETS), REST])
        return ["svmRank(cluster,affordance,rank!)", f"rank = {{{names}}}"]

    def _extra_formulas(self) -> list[str]:
        return ["svmRank(?c,?a,+?k) ^ hasAffordance(?c,?a)"]

    def _rank_atoms(self, ranks: np.ndarray) -> list[list[str]]:
        affordances = self.svm.affordances if self.svm is not None else ()
        return [
            [
                f"svmRank({OBJECT},{a},{bucket(int(r))})"
                for a, r in zip(affordances, row, strict=True)
            ]
            for row in ranks
        ]

    def _extra_train_atoms(self, worlds: Sequence[World]) -> list[list[str]]:
        return self._rank_atoms(self._train_ranks)

    def _extra_query_atoms(
        self, values: Sequence[Mapping[str, Mapping[str, float]]]
    ) -> list[list[str]]:
        if self.svm is None or self.svm.encoder is None:
            raise ReasonerError("svm_kb: predict before fit")
        x = self.svm.encoder.labels([Labels(v) for v in values])
        return self._rank_atoms(self.svm.ranks(x))
