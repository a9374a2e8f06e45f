"""Point-wise refinement of the patch labels (``regions=patches``, ``models.refine=true``).

The patch SVM labels whole patches, so a patch that straddles two regions puts all its
points on one side of the boundary.  The refiner gives every point of the target its own label
from the point's shape context and the SVM decision values of its patch
(:func:`graspaff_perception.patches.features.point_features`), with an ensemble of small multi-layer
perceptrons fitted with different seeds on different subsets of the points, whose softmax
outputs are averaged: a single network's confident mistakes (a few far points given another
region's label) are mostly its own, so the mean is right where one member is wrong.
The members are trained with scikit-learn on the same rendered, ground-truth-labelled views as
the SVM and stored as plain arrays (``.npz``, ``allow_pickle=False``), evaluated in numpy.

The context stage (``context=true``) is auto-context (Tu & Bai, "Auto-context and its
application to high-level vision tasks", CVPR 2008): gradient-boosted decision trees
(:class:`PointTrees`) read the refiner inputs of every point the refiner was unsure of,
together with the refiner's probabilities around it (:func:`context_features`: in image
windows round its pixel and over its nearest points in 3-D, with how much of the window the
target fills and how far its neighbours are), and give those points' final probabilities.
Trees, because the boundaries left to place lie at exact proportions of an object on faces
with nothing else to mark them, and a tree splits a feature at an exact value.  They are
trained on views the refiner has not seen, so they learn where the refiner's mistakes lie: a
pixel of another region at an edge, inside a region that surrounds it, is one; a thin band
that the geometry says is there is not.
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.ndimage import uniform_filter
from scipy.spatial import cKDTree

from graspaff.types import FloatArray
from graspaff_perception.geometry import median
from graspaff_perception.svm import atomic_write_bytes

#: Half-widths (pixels) of the image windows, and the number of nearest points in 3-D, over
#: which :func:`context_features` averages the refiner's probabilities.
CONTEXT_WINDOWS_PX = (1, 3)
CONTEXT_NEIGHBOURS = 8
#: :meth:`PointTrees.leaves` sets aside the (row, tree) pairs at their leaves every this many
#: levels (each setting aside costs about what a level does).
TREE_COMPACT_LEVELS = 2


def n_context_features(n_classes: int) -> int:
    """Columns of :func:`context_features` for ``n_classes`` probability columns."""
    return n_classes * (2 + len(CONTEXT_WINDOWS_PX)) + len(CONTEXT_WINDOWS_PX) + 2


def context_features(
    points: FloatArray, pixels: npt.NDArray[np.int64], prob: FloatArray
) -> FloatArray:
    """The context stage's inputs for every target point, from the refiner's probabilities
    ``prob`` (N, C) of the points (N, 3) at ``pixels`` (N, 2; ``(v, u)``).

    Per point: its own probabilities; for each window of :data:`CONTEXT_WINDOWS_PX` the mean
    probabilities over the target pixels in the (2w+1)² window round its pixel and the share
    of the window they fill (below 1 at the silhouette); the mean probabilities of its
    :data:`CONTEXT_NEIGHBOURS` nearest points in 3-D; and the distances to its nearest and
    to its farthest of those neighbours, each over the object's median (above 1 where the
    surface is seen edge-on or past a depth step)."""
    prob = np.asarray(prob, dtype=np.float64)
    n, c = prob.shape
    if n == 0:
        return np.zeros((0, n_context_features(c)))
    v, u = pixels[:, 0], pixels[:, 1]
    pad = max(CONTEXT_WINDOWS_PX) + 1
    vv, uu = v - v.min() + pad, u - u.min() + pad
    canvas = np.zeros((c + 1, vv.max() + pad + 1, uu.max() + pad + 1))
    canvas[0, vv, uu] = 1.0
    canvas[1:, vv, uu] = prob.T
    cols = [prob]
    for w in CONTEXT_WINDOWS_PX:
        mean = uniform_filter(canvas, size=(1, 2 * w + 1, 2 * w + 1), mode="constant")
        fill = mean[0, vv, uu]
        cols += [mean[1:, vv, uu].T / np.maximum(fill, 1e-12)[:, None], fill[:, None]]
    k = min(CONTEXT_NEIGHBOURS + 1, n)
    dist, near = cKDTree(points).query(points, k=k)
    dist, near = dist.reshape(n, k), near.reshape(n, k)
    if k > 1:
        around = np.take(prob, near[:, 1], axis=0)  # the neighbours' mean, in numpy's order
        for j in range(2, k):
            around += np.take(prob, near[:, j], axis=0)
        cols.append(around / (k - 1))
        spacing = [dist[:, 1], dist[:, -1]]
    else:  # a single point is its own neighbourhood
        cols.append(prob)
        spacing = [np.ones(n), np.ones(n)]
    cols += [(d / max(float(median(d)), 1e-12))[:, None] for d in spacing]
    return np.hstack(cols)


def save_arrays(path: Path, arrays: dict[str, np.ndarray], meta: dict[str, Any] | None) -> None:
    """``arrays`` and the JSON ``meta`` as one compressed ``.npz``, written atomically."""
    arrays = {**arrays, "meta": np.frombuffer(json.dumps(meta or {}).encode(), dtype=np.uint8)}
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)  # type: ignore[arg-type]
    atomic_write_bytes(path, buf.getvalue())


def unsure_points(prob: FloatArray, context: FloatArray, below: float) -> npt.NDArray[np.bool_]:
    """The points the context model re-reads: those whose refiner probability ``prob`` is
    under ``below`` for every region, and those whose 3×3 image window (``context``, the
    :func:`context_features` of ``prob``) gives their region under half the mean probability
    (a lone pixel of one region among another's, however sure the refiner was)."""
    label = np.argmax(prob, axis=1)
    window = context[np.arange(len(prob)), prob.shape[1] + label]
    out: npt.NDArray[np.bool_] = (prob.max(axis=1) < below) | (window < 0.5)
    return out


def _row_reduce(op: np.ufunc, x: FloatArray) -> FloatArray:
    """``op.reduce(x, axis=1)`` for a few columns, column by column from the first (the same
    result; numpy reduces a short last axis slowly)."""
    out = x[:, 0].copy()
    for j in range(1, x.shape[1]):
        op(out, x[:, j], out=out)
    return out


@dataclass(frozen=True)
class PointMlp:
    """A ReLU multi-layer perceptron over standardised features (softmax output).

    Its layers are float32 (several times faster than float64 here; the probabilities differ
    by about 1e-5): those given in float64 are converted once."""

    classes: npt.NDArray[np.int64]
    mean: FloatArray
    scale: FloatArray
    weights: tuple[npt.NDArray[np.float32], ...]
    biases: tuple[npt.NDArray[np.float32], ...]

    def __post_init__(self) -> None:
        for name in ("weights", "biases"):
            layers = tuple(np.asarray(a, dtype=np.float32) for a in getattr(self, name))
            object.__setattr__(self, name, layers)

    def logits(self, x: FloatArray) -> FloatArray:
        """The output layer (standardised in float64, then float32 throughout)."""
        h = ((np.asarray(x, dtype=np.float64) - self.mean) / self.scale).astype(np.float32)
        for k, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = h @ w
            h += b
            if k < len(self.weights) - 1:
                np.maximum(h, 0.0, out=h)
        return h.astype(np.float64)

    def probabilities(self, x: FloatArray) -> FloatArray:
        """Softmax over the classes (columns in ``classes`` order)."""
        z = self.logits(x)
        e = np.exp(z - _row_reduce(np.maximum, z)[:, None])
        return e / _row_reduce(np.add, e)[:, None]

    def predict(self, x: FloatArray) -> npt.NDArray[np.int64]:
        return self.classes[np.argmax(self.logits(x), axis=1)]

    def arrays(self, prefix: str = "") -> dict[str, np.ndarray]:
        """The perceptron as named arrays (what :class:`PointEnsemble` saves)."""
        out = {f"{prefix}{k}": getattr(self, k) for k in ("classes", "mean", "scale")}
        for k, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            out[f"{prefix}w_{k}"], out[f"{prefix}b_{k}"] = w, b
        return out

    @classmethod
    def from_arrays(cls, f: Any, prefix: str = "") -> PointMlp:
        """The perceptron whose arrays ``f`` (an open ``.npz``) holds under ``prefix``."""
        n = sum(1 for k in f.files if k.startswith(f"{prefix}w_"))
        return cls(
            classes=f[f"{prefix}classes"],
            mean=f[f"{prefix}mean"],
            scale=f[f"{prefix}scale"],
            weights=tuple(f[f"{prefix}w_{k}"] for k in range(n)),
            biases=tuple(f[f"{prefix}b_{k}"] for k in range(n)),
        )


@dataclass(frozen=True)
class PointEnsemble:
    """Perceptrons over the same features and classes; probabilities are their mean."""

    members: tuple[PointMlp, ...]

    def __post_init__(self) -> None:
        if not self.members:
            raise ValueError("an ensemble needs at least one member")
        first = self.members[0]
        for m in self.members[1:]:
            if m.mean.shape != first.mean.shape or not np.array_equal(m.classes, first.classes):
                raise ValueError("ensemble members differ in their features or classes")

    @property
    def classes(self) -> npt.NDArray[np.int64]:
        return self.members[0].classes

    @property
    def n_features(self) -> int:
        return int(self.members[0].mean.shape[0])

    def probabilities(self, x: FloatArray) -> FloatArray:
        """The members' mean softmax (columns in ``classes`` order)."""
        return np.mean([m.probabilities(x) for m in self.members], axis=0)

    def predict(self, x: FloatArray) -> npt.NDArray[np.int64]:
        return self.classes[np.argmax(self.probabilities(x), axis=1)]

    def save(self, path: Path, meta: dict[str, Any] | None = None) -> None:
        """One ``.npz``: member j's arrays under the prefix ``j/``, and the JSON ``meta``."""
        arrays: dict[str, np.ndarray] = {"n_members": np.array(len(self.members))}
        for j, m in enumerate(self.members):
            arrays.update(m.arrays(f"{j}/"))
        save_arrays(path, arrays, meta)

    @classmethod
    def load(cls, path: Path) -> tuple[PointEnsemble, dict[str, Any]]:
        """A saved ensemble (or a single perceptron saved without member prefixes)."""
        with np.load(path, allow_pickle=False) as f:
            if "n_members" in f.files:
                n = int(f["n_members"])
                members = tuple(PointMlp.from_arrays(f, f"{j}/") for j in range(n))
            else:
                members = (PointMlp.from_arrays(f),)
            meta = json.loads(bytes(f["meta"]).decode() or "{}")
        return cls(members), meta


def fit_point_mlp(
    x: FloatArray,
    y: npt.NDArray[np.int64],
    hidden: tuple[int, ...] = (128, 128, 64),
    seed: int = 0,
    max_iter: int = 80,
    batch_size: int = 512,
) -> PointMlp:
    """Train with scikit-learn (Adam, early stopping on a 10 % split) and keep the arrays."""
    import warnings

    from sklearn.exceptions import ConvergenceWarning
    from sklearn.neural_network import MLPClassifier

    mean, scale = x.mean(axis=0), x.std(axis=0) + 1e-9
    clf = MLPClassifier(
        hidden,
        alpha=1e-4,
        batch_size=min(batch_size, max(1, len(x) * 9 // 10)),  # early stopping keeps 90 %
        max_iter=max_iter,
        early_stopping=True,
        random_state=seed,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        clf.fit((x - mean) / scale, y)
    return PointMlp(
        classes=np.asarray(clf.classes_, np.int64),
        mean=mean,
        scale=scale,
        weights=tuple(np.asarray(w) for w in clf.coefs_),
        biases=tuple(np.asarray(b) for b in clf.intercepts_),
    )


def fit_point_ensemble(
    x: FloatArray,
    y: npt.NDArray[np.int64],
    members: int = 3,
    points_per_member: int | None = None,
    seed: int = 0,
    **kwargs: Any,
) -> PointEnsemble:
    """``members`` perceptrons (:func:`fit_point_mlp`), member j with seed ``seed + j`` on its
    own seeded random subset of ``points_per_member`` rows (all rows when None)."""
    rng = np.random.default_rng(seed)
    n = len(x) if points_per_member is None else min(len(x), points_per_member)
    fitted = []
    for j in range(members):
        idx = rng.choice(len(x), n, replace=False) if n < len(x) else np.arange(len(x))
        fitted.append(fit_point_mlp(x[idx], y[idx], seed=seed + j, **kwargs))
    return PointEnsemble(tuple(fitted))


@dataclass(frozen=True)
class PointTrees:
    """Gradient-boosted decision trees over point features (multi-class: one tree per class
    and round, softmax of the summed leaf values), stored as arrays and evaluated in numpy.

    Node ``k`` of tree ``t`` sends a point to ``left[t, k]`` when its feature
    ``feature[t, k]`` is at most ``threshold[t, k]`` (a missing value where
    ``missing_left[t, k]``), else to ``right[t, k]``; a leaf is its own child, so every
    point has reached its leaf after ``depth`` steps.  A tree adds ``value`` at that leaf to
    the logit of class ``tree_class[t]``, starting from ``baseline``."""

    classes: npt.NDArray[np.int64]
    n_inputs: int
    baseline: FloatArray  # (C,)
    tree_class: npt.NDArray[np.int64]  # (T,) index into classes
    feature: npt.NDArray[np.int64]  # (T, M)
    threshold: FloatArray  # (T, M)
    left: npt.NDArray[np.int64]  # (T, M)
    right: npt.NDArray[np.int64]  # (T, M)
    missing_left: npt.NDArray[np.bool_]  # (T, M)
    value: FloatArray  # (T, M)
    depth: int
    _children: npt.NDArray[np.int32] = field(init=False, repr=False, compare=False)
    _feature: npt.NDArray[np.int32] = field(init=False, repr=False, compare=False)
    _roots: npt.NDArray[np.int32] = field(init=False, repr=False, compare=False)
    _inner: npt.NDArray[np.bool_] = field(init=False, repr=False, compare=False)
    _class_trees: tuple[npt.NDArray[np.int64], ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n_trees, width = self.feature.shape
        shapes = [getattr(self, k).shape for k in ("threshold", "left", "right", "value")]
        if any(sh != (n_trees, width) for sh in [*shapes, self.missing_left.shape]):
            raise ValueError(f"tree arrays differ in shape from feature's {(n_trees, width)}")
        if self.tree_class.shape != (n_trees,) or self.baseline.shape != self.classes.shape:
            raise ValueError("tree_class needs one entry a tree, baseline one a class")
        for name, bound in (("feature", self.n_inputs), ("left", width), ("right", width)):
            a = getattr(self, name)
            if a.min() < 0 or a.max() >= bound:
                raise ValueError(f"tree {name} indices outside 0..{bound - 1}")
        if self.tree_class.min() < 0 or self.tree_class.max() >= len(self.classes):
            raise ValueError(f"tree_class outside 0..{len(self.classes) - 1}")
        root = np.arange(n_trees, dtype=np.int32)[:, None] * width
        # flat node indices: children[2k] is node k's right child, children[2k + 1] its left
        children = np.stack([self.right + root, self.left + root], axis=-1).astype(np.int32)
        class_trees = tuple(np.flatnonzero(self.tree_class == c) for c in range(len(self.classes)))
        object.__setattr__(self, "_children", children.ravel())
        object.__setattr__(self, "_feature", self.feature.ravel().astype(np.int32))
        object.__setattr__(self, "_roots", root.ravel())
        own = np.arange(width)
        object.__setattr__(self, "_inner", ((self.left != own) | (self.right != own)).ravel())
        object.__setattr__(self, "_class_trees", class_trees)

    @property
    def n_features(self) -> int:
        return self.n_inputs

    def logits(self, x: FloatArray, chunk: int = 8192) -> FloatArray:
        """The summed leaf values per class, plus the baseline (``chunk`` rows at a time).
        Each row's sums are taken on their own (numpy's sum over that row's trees), so they
        do not depend on the chunk or on the other rows, as a matrix product's would on the
        BLAS's blocking."""
        x = np.asarray(x, dtype=np.float64)
        if len(x) > chunk:
            return np.vstack([self.logits(x[i : i + chunk]) for i in range(0, len(x), chunk)])
        leaf = self.value.ravel()[self.leaves(x)].reshape(len(x), len(self._roots))
        out: FloatArray = (
            np.column_stack([leaf[:, trees].sum(axis=1) for trees in self._class_trees])
            + self.baseline
        )
        return out

    def leaves(self, x: FloatArray) -> npt.NDArray[np.int32]:
        """The flat node index of the leaf that each row reaches in each tree (row r's in
        tree t at ``r * T + t``).  The (row, tree) pairs are walked down a level at a time;
        every :data:`TREE_COMPACT_LEVELS` levels the pairs that have reached their leaf are
        set aside (a fifth after one level, two fifths after two, four fifths after six on
        the shipped context model), so the deeper levels move only the rest."""
        x = np.asarray(x, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.n_inputs:
            raise ValueError(f"trees read rows of {self.n_inputs} inputs, got shape {x.shape}")
        n, n_trees = len(x), len(self._roots)
        xs = np.ascontiguousarray(x).ravel()
        feature, threshold = self._feature, self.threshold.ravel()
        missing = self.missing_left.ravel() if np.isnan(xs).any() else None
        node = np.tile(self._roots, n)
        row = np.repeat(np.arange(n, dtype=np.int32) * self.n_inputs, n_trees)
        leaf = np.empty(n * n_trees, np.int32)  # every pair's node when last set down
        where = np.arange(n * n_trees)  # the pairs that ``node`` holds
        for level in range(1, self.depth + 1):
            v = xs[row + feature[node]]
            go_left = v <= threshold[node]
            if missing is not None:
                go_left |= np.isnan(v) & missing[node]
            node = self._children[2 * node + go_left]
            if level % TREE_COMPACT_LEVELS == 0 and level < self.depth:
                leaf[where] = node
                inner = np.flatnonzero(self._inner[node])
                node, row, where = node[inner], row[inner], where[inner]
        leaf[where] = node
        return leaf

    def probabilities(self, x: FloatArray) -> FloatArray:
        """Softmax over the classes (columns in ``classes`` order)."""
        z = self.logits(x)
        e = np.exp(z - z.max(axis=1, keepdims=True))
        return e / e.sum(axis=1, keepdims=True)

    def predict(self, x: FloatArray) -> npt.NDArray[np.int64]:
        return self.classes[np.argmax(self.logits(x), axis=1)]

    def save(self, path: Path, meta: dict[str, Any] | None = None) -> None:
        """One ``.npz`` of the arrays (``kind`` "trees") and the JSON ``meta``."""
        arrays: dict[str, np.ndarray] = {
            "kind": np.array("trees"),
            "n_inputs": np.array(self.n_inputs),
            "depth": np.array(self.depth),
        }
        for k in TREE_ARRAYS:
            arrays[k] = getattr(self, k)
        save_arrays(path, arrays, meta)

    @classmethod
    def load(cls, path: Path) -> tuple[PointTrees, dict[str, Any]]:
        """Saved trees and their ``meta``; a ValueError for a file of another kind."""
        with np.load(path, allow_pickle=False) as f:
            if "kind" not in f.files or str(f["kind"]) != "trees":
                raise ValueError(f"{path} holds no trees (a perceptron ensemble?)")
            got = {k: f[k] for k in TREE_ARRAYS}
            meta = json.loads(bytes(f["meta"]).decode() or "{}")
            return (
                cls(n_inputs=int(f["n_inputs"]), depth=int(f["depth"]), **got),
                meta,
            )


TREE_ARRAYS = (
    "classes",
    "baseline",
    "tree_class",
    "feature",
    "threshold",
    "left",
    "right",
    "missing_left",
    "value",
)


def fit_point_trees(
    x: FloatArray,
    y: npt.NDArray[np.int64],
    rounds: int = 200,
    learning_rate: float = 0.1,
    max_leaves: int = 31,
    max_depth: int = 10,
    seed: int = 0,
) -> PointTrees:
    """Train scikit-learn's histogram gradient boosting (no early stopping) and keep the
    trees as arrays."""
    from sklearn.ensemble import HistGradientBoostingClassifier

    clf = HistGradientBoostingClassifier(
        max_iter=rounds,
        learning_rate=learning_rate,
        max_leaf_nodes=max_leaves,
        max_depth=max_depth,
        early_stopping=False,
        random_state=seed,
    )
    clf.fit(x, y)
    return trees_from_sklearn(clf, x.shape[1])


def trees_from_sklearn(clf: Any, n_inputs: int) -> PointTrees:
    """A fitted ``HistGradientBoostingClassifier``'s trees as :class:`PointTrees` (numerical
    features; two classes or more)."""
    trees = [t.nodes for per_round in clf._predictors for t in per_round]
    width = max(len(t) for t in trees)
    shape = (len(trees), width)
    feature = np.zeros(shape, np.int64)
    threshold = np.zeros(shape)
    left = np.tile(np.arange(width, dtype=np.int64), (len(trees), 1))  # leaves: themselves
    right = left.copy()
    missing_left = np.zeros(shape, bool)
    value = np.zeros(shape)
    for t, nodes in enumerate(trees):
        k = np.arange(len(nodes))
        inner = ~nodes["is_leaf"].astype(bool)
        feature[t, k] = np.where(inner, nodes["feature_idx"], 0)
        threshold[t, k] = nodes["num_threshold"]
        left[t, k[inner]] = nodes["left"][inner]
        right[t, k[inner]] = nodes["right"][inner]
        missing_left[t, k] = nodes["missing_go_to_left"].astype(bool)
        value[t, k] = np.where(inner, 0.0, nodes["value"])
    baseline = np.asarray(clf._baseline_prediction, np.float64).ravel()
    tree_class = np.tile(np.arange(len(baseline), dtype=np.int64), len(clf._predictors))
    if len(clf.classes_) == 2:  # one tree a round, the second class's logit; the first's is 0
        baseline, tree_class = np.array([0.0, baseline[0]]), tree_class + 1
    depth = max(int(t["depth"].max()) for t in trees)
    return PointTrees(
        classes=np.asarray(clf.classes_, np.int64),
        n_inputs=n_inputs,
        baseline=baseline,
        tree_class=tree_class,
        feature=feature,
        threshold=threshold,
        left=left,
        right=right,
        missing_left=missing_left,
        value=value,
        depth=depth,
    )
