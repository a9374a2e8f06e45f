"""The learned region models: their files, and every target point's label from them.

A model set is a patch SVM on the patch features (:mod:`graspaff_perception.svm`), a
point-wise refiner that reads each point's features and its patch's SVM scores, and a context
model (gradient-boosted trees) that re-reads the points the refiner was unsure of from their
refiner inputs, their distances from the object's ends and top and the refiner's
probabilities around them (:mod:`graspaff_perception.refine`).  Each model's probabilities
are averaged over ``draws`` differently down-sampled decompositions, draw k read by model set
k mod the number of sets.
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from graspaff.types import FloatArray
from graspaff_perception.manifest import ModelFileError, check_model_file
from graspaff_perception.patches.config import ModelsConfig, PatchesConfig
from graspaff_perception.patches.decompose import Decomposition, decompose, downsample
from graspaff_perception.patches.features import (
    N_POINT_DISTANCES,
    N_POINT_FEATURES,
    context_inputs,
    patch_features,
    point_features,
)
from graspaff_perception.patches.segment import Target
from graspaff_perception.refine import (
    PointEnsemble,
    PointTrees,
    context_features,
    n_context_features,
    unsure_points,
)
from graspaff_perception.svm import RbfSvm

M = TypeVar("M", PointEnsemble, PointTrees)
MODEL_DIR = Path(__file__).resolve().parent.parent / "models"
DEFAULT_SVM = MODEL_DIR / "regions_svm.npz"
DEFAULT_REFINER = MODEL_DIR / "regions_refine.npz"
DEFAULT_CONTEXT = MODEL_DIR / "regions_context.npz"
SET_FILES = ("regions_svm.npz", "regions_refine.npz", "regions_context.npz")  # one set
RETRAIN = "run `graspaff task=train_perception task.cnn=false`"


@dataclass(frozen=True)
class ModelSet:
    """One trained set of the region models: the patch SVM, the refiner that reads its scores
    and the context model that reads the refiner (None where switched off)."""

    svm: RbfSvm
    refiner: PointEnsemble | None
    context: PointTrees | None


def set_folder(name: str) -> Path:
    """The folder of a ``more_sets`` entry: a bare name is one of the package's models/."""
    path = Path(name)
    return MODEL_DIR / path if len(path.parts) == 1 and not path.is_absolute() else path


def load_model_sets(config: ModelsConfig) -> tuple[list[ModelSet], str]:
    """The model sets ``config`` names (its files, or the shipped ones, then each of
    ``more_sets``), and why the stage cannot run ("" when it can): then only the sets before
    the one that failed."""
    first = load_model_set(
        Path(config.model) if config.model else DEFAULT_SVM,
        Path(config.refiner) if config.refiner else DEFAULT_REFINER,
        Path(config.context_model) if config.context_model else DEFAULT_CONTEXT,
        "",
        config,
    )
    if isinstance(first, str):
        return [], first
    sets = [first]
    for name in config.more_sets:
        folder = set_folder(name)
        where = f" (regions.models.more_sets entry {name!r})"
        svm, refiner, context = (folder / f for f in SET_FILES)
        more = load_model_set(svm, refiner, context, where, config)
        if isinstance(more, str):
            return sets, more
        for what, a, b in (
            ("SVM", first.svm, more.svm),
            ("refiner", first.refiner, more.refiner),
        ):
            if a is not None and b is not None and not np.array_equal(a.classes, b.classes):
                return sets, (
                    f"the {what} in {folder}{where} gives regions other than the first "
                    f"set's ({first.svm.classes.tolist()})"
                )
        sets.append(more)
    return sets, ""


def load_model_set(
    path: Path, refiner_path: Path, context_path: Path, where: str, config: ModelsConfig
) -> ModelSet | str:
    """The models of one set as ``config`` switches them on, or why they cannot be loaded
    (``where`` names the config entry, if any)."""
    if not path.exists():
        return f"no region SVM at {path}{where}; run `graspaff task=train_perception`"
    try:
        check_model_file(path)
        svm, _ = RbfSvm.load(path)
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, ModelFileError) as exc:
        return f"unreadable region SVM {path}{where}: {type(exc).__name__}: {exc}"
    if not config.refine:
        return ModelSet(svm, None, None)
    n_scores = len(svm.classes)
    refiner = load_point_model(
        PointEnsemble,
        refiner_path,
        f"region refiner{where}",
        N_POINT_FEATURES + n_scores,
        f"{N_POINT_FEATURES} per point + {n_scores} SVM scores of {path.name}",
        "regions.models.refine",
    )
    if isinstance(refiner, str):
        return refiner
    if not config.context:
        return ModelSet(svm, refiner, None)
    n_context = n_context_features(len(refiner.classes))
    context = load_point_model(
        PointTrees,
        context_path,
        f"region context model{where}",
        refiner.n_features + N_POINT_DISTANCES + n_context,
        f"the refiner's {refiner.n_features} inputs + {N_POINT_DISTANCES} distances + "
        f"{n_context} context features",
        "regions.models.context",
    )
    if isinstance(context, str):
        return context
    if not np.array_equal(context.classes, refiner.classes):
        return (
            f"region context model {context_path}{where} gives regions "
            f"{context.classes.tolist()}, the refiner {refiner.classes.tolist()}"
        )
    return ModelSet(svm, refiner, context)


def load_point_model(
    kind: type[M], path: Path, what: str, n_features: int, layout: str, switch: str
) -> M | str:
    """The ``kind`` of model saved at ``path``, or why it cannot be loaded (``switch``: the
    setting that turns it off)."""
    if not path.exists():
        return f"no {what} at {path}; {RETRAIN} or set {switch}=false"
    try:
        check_model_file(path)
        model, _ = kind.load(path)
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, ModelFileError) as exc:
        return f"unreadable {what} {path}: {type(exc).__name__}: {exc}"
    if model.n_features != n_features:
        return (
            f"{what} {path} takes {model.n_features} features, expected {n_features} "
            f"({layout}); {RETRAIN}"
        )
    return model


def draw(
    target: Target, eye: FloatArray, config: PatchesConfig, seed: int
) -> tuple[Decomposition, npt.NDArray[np.int64]]:
    """One draw: the target's points down-sampled with ``seed`` and decomposed (its k-means
    seeded alike), and the down-sampled point nearest each full-resolution point."""
    dec = decompose(
        downsample(target.points, config.decompose.max_points, seed),
        eye,
        config.decompose,
        config.features,
        seed,
        support_z=target.support_z,
    )
    _, near = cKDTree(dec.points).query(target.points, k=1)
    return dec, near


def label_points(
    sets: list[ModelSet], target: Target, eye: FloatArray, config: PatchesConfig
) -> tuple[Decomposition, npt.NDArray[np.int64], FloatArray]:
    """Label every (full-resolution) point of the target: the SVM label of its nearest
    down-sampled point's patch, or the refiner's from the point's own features and that
    patch's SVM scores; the points it was unsure of (largest probability under
    ``context_below``) re-read by the context model when there is one.  Each model's
    scores are averaged over ``draws`` decompositions of differently down-sampled points
    (where a draw puts a patch, the object's ends and its frame moves a boundary that
    the models place from them by a pixel or two), draw k read by model set k mod the
    number of sets (each set's mistakes are its training's own).  Also the first draw's
    decomposition and each label's confidence (the last model's probability; 0 for SVM
    labels)."""
    models_config = config.models
    pts = target.points
    read = []  # (its set, the draw's decomposition, nearest down-sampled point, SVM scores)
    for k in range(models_config.draws):
        models = sets[k % len(sets)]
        d, near = draw(target, eye, config, config.seed + k)
        read.append((models, d, near, models.svm.decision(patch_features(d))))
    dec = read[0][1]
    if not models_config.refine:
        votes = np.mean([scores[d.patch[near]] for _, d, near, scores in read], axis=0)
        return dec, sets[0].svm.classes[np.argmax(votes, axis=1)], np.zeros(len(pts))
    xs, probs = [], []
    for models, d, near, scores in read:
        assert models.refiner is not None
        xs.append(point_features(d, scores, pts, near))
        probs.append(models.refiner.probabilities(xs[-1]))
    prob = np.mean(probs, axis=0)
    assert sets[0].refiner is not None
    classes = sets[0].refiner.classes
    if not models_config.context:
        return dec, classes[np.argmax(prob, axis=1)], prob.max(axis=1)
    ctx = context_features(pts, target.pixels, prob)
    mixed = prob.copy()
    unsure = unsure_points(prob, ctx, models_config.context_below)
    if unsure.any():
        reread = []
        for (models, d, *_), x in zip(read, xs, strict=True):
            assert models.context is not None
            inputs = context_inputs(d, pts[unsure], x[unsure], ctx[unsure])
            reread.append(models.context.probabilities(inputs))
        mixed[unsure] = np.mean(reread, axis=0)
    labels = keep_regions(
        classes[np.argmax(prob, axis=1)],
        classes[np.argmax(mixed, axis=1)],
        config.decompose.min_patch_points,
    )
    return dec, labels, mixed[np.arange(len(pts)), np.searchsorted(classes, labels)]


def keep_regions(
    before: npt.NDArray[np.int64], after: npt.NDArray[np.int64], min_points: int
) -> npt.NDArray[np.int64]:
    """``after`` (a re-labelling of ``before``), except that a region that had at least
    ``min_points`` points before and has fewer after keeps its points: the context stage may
    move a region's boundary but not take the region away (a thin band seen edge-on is a
    region, and a missing one costs the most in d_h)."""
    out = after.copy()
    for r in np.unique(before):
        was = before == r
        if was.sum() >= min_points and (after == r).sum() < min_points:
            out[was] = r
    return out
