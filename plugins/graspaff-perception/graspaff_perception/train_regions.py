"""Training and evaluating the region SVM of ``regions=patches`` on rendered catalogue objects.

Training views: every catalogue class, instance seeds ``0..n_instances-1`` (+ ``seed`` offset),
head-camera frames of the simulator's scenes (:mod:`graspaff_perception.scene_data`: one of
the class's locations or any, the scene's seeded pose and distractors).
Each view is decomposed into patches exactly as at run time, and each patch is labelled with
the majority ground-truth region of its points (from the models' per-part region labels).
The point-wise refiner (:mod:`graspaff_perception.refine`) is trained on views rendered the
same way (its own instance seeds), on a seeded subset of every view's full-resolution target
points (as it labels them at run time), each with the ground-truth region of its pixel, the
shipped SVM's patch scores as inputs.  The context model is trained the same way on the
refiner's inputs and the context features of its probabilities, on instance seeds of its own.
Evaluation uses unseen instance seeds (``10_000 + ...``) and reports d_h per shape context.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Generic, TypeVar

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from graspaff.catalogue import load_catalogue
from graspaff.types import FloatArray, NoResult, Regions
from graspaff_perception.metrics import (
    SHAPE_CONTEXT,
    project_to_image,
    region_hausdorff,
    region_rectangle_hausdorff,
)
from graspaff_perception.patches import Patches, PatchesConfig
from graspaff_perception.patches.decompose import Decomposition, decompose, downsample
from graspaff_perception.patches.features import context_inputs, patch_features, point_features
from graspaff_perception.patches.segment import Target, segment_target
from graspaff_perception.refine import (
    PointEnsemble,
    PointTrees,
    context_features,
    fit_point_ensemble,
    fit_point_trees,
    unsure_points,
)
from graspaff_perception.scene_data import LabelledFrame, SceneRenderer, labelled_frames, plan
from graspaff_perception.svm import RbfSvm, fit_rbf_svm

PointModel = TypeVar("PointModel", PointEnsemble, PointTrees)

EVAL_INSTANCE_OFFSET = 10_000
Progress = Callable[[int, int], None]


def views(
    classes: Sequence[str],
    instance_seeds: Iterable[int],
    render_seed: int,
    renderer: SceneRenderer | None = None,
) -> Iterable[LabelledFrame]:
    """One head-camera frame per (instance seed, class), in the simulator's scenes."""
    items = [
        (scene, name, inst)
        for k, inst in enumerate(instance_seeds)
        for scene, name, _ in plan(len(classes), render_seed + 1000 * k, inst, classes)
    ]
    for lfs in labelled_frames(items, render_seed, renderer):
        yield from lfs


def _decomposed_view(
    lf: LabelledFrame, config: PatchesConfig
) -> tuple[Target, Decomposition, npt.NDArray[np.int64]] | None:
    """One view segmented and decomposed as at run time, and the ground-truth region of every
    full-resolution target point."""
    target = segment_target(lf.frame, config.segment, config.seed)
    if isinstance(target, NoResult):
        return None
    truth = lf.region_mask[target.pixels[:, 0], target.pixels[:, 1]].astype(np.int64)
    small = downsample(target.points, config.decompose.max_points, config.seed)
    eye = lf.frame.extrinsics[:3, 3]
    dec = decompose(
        small, eye, config.decompose, config.features, config.seed, support_z=target.support_z
    )
    return target, dec, truth


def patch_dataset(lf: LabelledFrame, config: PatchesConfig) -> tuple[FloatArray, np.ndarray] | None:
    """Features and majority ground-truth region of every patch of one view."""
    got = _decomposed_view(lf, config)
    if got is None:
        return None
    target, dec, truth = got
    _, near = cKDTree(target.points).query(dec.points, k=1)
    point_truth = truth[near]  # of the down-sampled points
    feats = patch_features(dec)
    y = np.zeros(len(feats), np.int64)
    for j in range(len(feats)):
        counts = np.bincount(point_truth[dec.patch == j], minlength=4)
        counts[0] = 0
        y[j] = int(np.argmax(counts)) if counts.sum() else 0
    keep = y > 0
    return feats[keep], y[keep]


def point_dataset(
    lf: LabelledFrame,
    config: PatchesConfig,
    svm: RbfSvm,
    per_view: int = 800,
    rng: np.random.Generator | None = None,
    refiner: PointEnsemble | None = None,
) -> tuple[FloatArray, np.ndarray] | None:
    """Features and ground-truth region of (at most ``per_view``, a random subset of) the
    full-resolution target points of one view, as the refiner sees them at run time, or with
    ``refiner`` as the context model sees them: of those, the ones the refiner is unsure of
    (``config.models.context_below``), with the inputs that :func:`context_inputs` lays out (the
    context features from its probabilities on all the view's points)."""
    got = _decomposed_view(lf, config)
    if got is None:
        return None
    target, dec, truth = got
    rng = rng or np.random.default_rng(0)
    idx = rng.choice(len(truth), min(per_view, len(truth)), replace=False)
    scores = svm.decision(patch_features(dec))
    if refiner is None:
        x = point_features(dec, scores, target.points[idx])
    else:
        x = point_features(dec, scores, target.points)
        prob = refiner.probabilities(x)
        ctx = context_features(target.points, target.pixels, prob)
        idx = idx[unsure_points(prob[idx], ctx[idx], config.models.context_below)]
        x = context_inputs(dec, target.points[idx], x[idx], ctx[idx])
    y = truth[idx]
    return x[y > 0], y[y > 0]


@dataclass
class PointTrainResult(Generic[PointModel]):
    """A fitted point model (the refiner or the context model) and what it was fitted on."""

    model: PointModel
    n_views: int
    n_points: int
    train_accuracy: float


def _collect_points(
    svm: RbfSvm,
    n_instances: int,
    seed: int,
    config: PatchesConfig | None,
    classes: Sequence[str] | None,
    progress: Progress | None,
    per_view: int,
    refiner: PointEnsemble | None = None,
) -> tuple[FloatArray, npt.NDArray[np.int64], int]:
    """:func:`point_dataset`'s points of ``n_instances`` rendered views per class (instance
    seeds ``seed..``), and the number of views that gave any."""
    config = config or PatchesConfig()
    classes = list(classes or load_catalogue())
    xs, ys = [], []
    total = n_instances * len(classes)
    rng = np.random.default_rng(seed)
    for k, lf in enumerate(views(classes, range(seed, seed + n_instances), seed)):
        got = point_dataset(lf, config, svm, per_view, rng, refiner)
        if got is not None and len(got[1]):
            xs.append(got[0])
            ys.append(got[1])
        if progress:
            progress(k + 1, total)
    return np.concatenate(xs), np.concatenate(ys), len(xs)


def train_region_refiner(
    svm: RbfSvm,
    n_instances: int = 10,
    seed: int = 100,
    config: PatchesConfig | None = None,
    classes: Sequence[str] | None = None,
    max_points: int = 600_000,
    members: int = 3,
    progress: Progress | None = None,
) -> PointTrainResult[PointEnsemble]:
    """The point-wise refiner: 800 points a view, perceptrons of 128-128-64 units."""
    x, y, n_views = _collect_points(svm, n_instances, seed, config, classes, progress, per_view=800)
    model = fit_point_ensemble(x, y, members, points_per_member=max_points, seed=seed)
    acc = float((model.predict(x) == y).mean())  # over all the rendered points
    return PointTrainResult(model, n_views, len(x), acc)


def train_region_context(
    svm: RbfSvm,
    refiner: PointEnsemble,
    n_instances: int = 40,
    seed: int = 200,
    config: PatchesConfig | None = None,
    classes: Sequence[str] | None = None,
    rounds: int = 200,
    max_depth: int = 10,
    progress: Progress | None = None,
) -> PointTrainResult[PointTrees]:
    """The context model on ``refiner``'s probabilities: gradient-boosted trees
    (:func:`fit_point_trees`, ``rounds`` of 31-leaf trees at most ``max_depth`` deep) on the
    points the refiner is unsure of among 2 000 random points of each view.  Its instance seeds
    must be ones the refiner was not trained on, so that the refiner makes there the
    mistakes it makes on new objects."""
    x, y, n_views = _collect_points(
        svm, n_instances, seed, config, classes, progress, per_view=2000, refiner=refiner
    )
    model = fit_point_trees(x, y, rounds=rounds, max_depth=max_depth, seed=seed)
    acc = float((model.predict(x) == y).mean())
    return PointTrainResult(model, n_views, len(x), acc)


@dataclass
class RegionTrainResult:
    svm: RbfSvm
    n_views: int
    n_patches: int
    train_accuracy: float


def train_region_svm(
    n_instances: int = 8,
    seed: int = 0,
    config: PatchesConfig | None = None,
    classes: Sequence[str] | None = None,
    c: float = 10.0,
    progress: Progress | None = None,
) -> RegionTrainResult:
    config = config or PatchesConfig()
    classes = list(classes or load_catalogue())
    xs, ys = [], []
    total = n_instances * len(classes)
    n_views = 0
    for k, lf in enumerate(views(classes, range(seed, seed + n_instances), seed)):
        got = patch_dataset(lf, config)
        if got is not None and len(got[1]):
            xs.append(got[0])
            ys.append(got[1])
            n_views += 1
        if progress:
            progress(k + 1, total)
    x, y = np.concatenate(xs), np.concatenate(ys)
    svm = fit_rbf_svm(x, y, c=c)
    acc = float((svm.predict(x) == y).mean())
    return RegionTrainResult(svm, n_views, len(y), acc)


def view_hausdorff(
    lf: LabelledFrame, regions: Regions | NoResult, info: dict[str, Any]
) -> tuple[float, float] | None:
    """Mean normalised d_h over regions (3-D and 2-D rectangles) of one view, or None when the
    view has no target points at all."""
    f = lf.frame
    mask = np.asarray(f.segmentation) == f.target_id
    from graspaff_perception.frames import finite_cloud

    obj, pix = finite_cloud(f, mask)
    if len(obj) < 20:
        return None
    truth_lab = lf.region_mask[pix[:, 0], pix[:, 1]]
    truth = {r: obj[truth_lab == r] for r in (1, 2, 3)}
    pred = (
        {} if isinstance(regions, NoResult) else {r: g.points for r, g in regions.regions.items()}
    )
    d3 = region_hausdorff(pred, truth, obj)
    uv_obj = project_to_image(obj, f)
    d2 = region_rectangle_hausdorff(
        {r: project_to_image(p, f) for r, p in pred.items()},
        {r: uv_obj[truth_lab == r] for r in (1, 2, 3)},
        uv_obj,
    )
    if not d3:
        return None
    return float(np.mean(list(d3.values()))), float(np.mean(list(d2.values())))


def evaluate_regions(
    patches: Patches,
    n_instances: int = 2,
    seed: int = 0,
    classes: Sequence[str] | None = None,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Mean d_h (3-D and 2-D) per shape context on unseen instances; per-class means too."""
    cat = load_catalogue()
    classes = list(classes or cat)
    seeds = range(EVAL_INSTANCE_OFFSET + seed, EVAL_INSTANCE_OFFSET + seed + n_instances)
    per_ctx: dict[str, list[tuple[float, float]]] = {}
    per_class: dict[str, list[tuple[float, float]]] = {}
    failures: dict[str, int] = {}
    total = n_instances * len(classes)
    for k, lf in enumerate(views(classes, seeds, EVAL_INSTANCE_OFFSET + seed)):
        regions, info = patches.run(lf.frame)
        if isinstance(regions, NoResult):
            failures[regions.reason] = failures.get(regions.reason, 0) + 1
        got = view_hausdorff(lf, regions, info)
        if got is not None:
            ctx = SHAPE_CONTEXT[cat[lf.object_name].shape]
            per_ctx.setdefault(ctx, []).append(got)
            per_class.setdefault(lf.object_name, []).append(got)
        if progress:
            progress(k + 1, total)
    mean = lambda v, i: float(np.mean([t[i] for t in v])) if v else float("nan")  # noqa: E731
    return {
        "hausdorff": {
            c: mean(per_ctx.get(c, []), 0)
            for c in ("cubic", "cylindrical", "irregular", "spherical")
        },
        "hausdorff_2d": {
            c: mean(per_ctx.get(c, []), 1)
            for c in ("cubic", "cylindrical", "irregular", "spherical")
        },
        "per_class": {n: [mean(v, 0), mean(v, 1)] for n, v in sorted(per_class.items())},
        "n_views": sum(len(v) for v in per_ctx.values()),
        "failures": failures,
    }


def save_region_svm(result: RegionTrainResult, path: Path, meta: dict[str, Any]) -> None:
    result.svm.save(
        path,
        {
            **meta,
            "n_views": result.n_views,
            "n_patches": result.n_patches,
            "train_accuracy": result.train_accuracy,
        },
    )
