"""``task=train_perception`` and ``task=eval_perception``.

``graspaff task=train_perception`` renders the datasets, trains the region models (the patch
SVM, the point-wise refiner, the context model) and the CNN and writes
``models/regions_svm.npz``, ``models/regions_refine.npz``, ``models/regions_context.npz``,
``models/cnn.pt`` and ``models/cnn.json`` (the model card) into ``models/`` in the run dir (or
``task.output``, e.g. the package's own ``models/`` to replace the shipped files), with
progress bars.

``graspaff task=eval_perception task.seed=S task.n_images=N`` takes ``N`` head-camera frames
of unseen instances (instance seeds ``20_000 + 1000·S + i``) in the simulator's scenes, cycling
through the catalogue's classes (:func:`graspaff_perception.scene_data.plan`), runs the
configured ``perception`` and ``regions`` implementations and
writes ``perception_eval.json`` (atomically), ``confusion.png`` and ``regions_figure.png`` (the
paper's Fig. 1/6: the head image with the predicted regions colour-coded and the top three
(affordance, region) labels from the configured reasoner).
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from omegaconf import DictConfig

from graspaff.catalogue import VOCABULARY, load_catalogue
from graspaff.figures import REGION_COLOURS, region_colour_255
from graspaff.registry import ConfigError, RunContext
from graspaff.types import ATTRIBUTES, CameraFrame, Labels, NoResult, Regions
from graspaff_perception.frames import with_truth
from graspaff_perception.manifest import write_manifest
from graspaff_perception.metrics import PAPER_HAUSDORFF, SHAPE_CONTEXT, bootstrap_ci
from graspaff_perception.svm import atomic_write_bytes, atomic_write_text

if TYPE_CHECKING:  # the simulator's frames are imported only when a task renders
    from graspaff_perception.refine import PointEnsemble
    from graspaff_perception.scene_data import LabelledFrame
    from graspaff_perception.train_regions import PointTrainResult

RESULT_FILE = "perception_eval.json"
CONTEXTS = ("cubic", "cylindrical", "irregular", "spherical")


def _progress(ctx: RunContext, description: str) -> Any:
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[info]}"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=ctx.console,
        transient=False,
        disable=ctx.console is None,
    )


# -- train -----------------------------------------------------------------------------------


@dataclass
class TrainPerceptionConfig:
    regions: bool = True  # train the region SVM (false: keep the one in `keep_from`)
    refine: bool = True  # train the regions' point-wise refiner (on the SVM just trained, or
    # the one kept; false: keep the one in `keep_from`)
    cnn: bool = True  # train the CNN
    region_instances: int = 10  # instances per class for the SVM
    refine_instances: int = 60  # instances per class for the refiner (seeds 100..)
    refine_points: int = 600_000  # refiner: training points per member (a seeded subset of the
    # 800 per view)
    refine_members: int = 3  # refiner: perceptrons in its ensemble (seeds 100.., mean output)
    context: bool = True  # train the regions' context model (on the refiner in use)
    context_instances: int = 40  # instances per class for it (seeds 200..: not the refiner's)
    context_rounds: int = 200  # context model: boosting rounds (31-leaf trees, one a region)
    context_depth: int = 10  # context model: the trees' largest depth
    trim_end_bumps: bool = False  # region models: their features with the end bumps left out
    # of the extents, as `regions.features.trim_end_bumps` does at run time (the shipped models
    # were trained without: false writes them again)
    n_episodes: int = 1500  # CNN: scene episodes (one new object instance each)
    views: int = 2  # CNN: head-camera views per episode (rest posture, then jittered)
    test_episodes: int = 210  # CNN: held-out episodes (unseen instances), one view each
    epochs: int = 32
    width: int = 24
    seed: int = 0
    threads: int = 2
    output: str = ""  # folder for the models; empty: models/ in the run dir (to replace
    # the shipped files, name the package's models/ folder explicitly)
    keep_from: str = ""  # folder of the SVM / refiner kept (task.regions / task.refine
    # false); empty: the package's models/ (the first set, in use)


def model_folders(c: TrainPerceptionConfig, run_dir: Path) -> tuple[Path, Path]:
    """Where the trained models go (``task.output``, else ``models/`` in the run dir: never
    the installed package unless named) and where the models kept come from
    (``task.keep_from``, else the package's shipped ones)."""
    from graspaff_perception import cnn as cnn_mod

    out = Path(c.output).expanduser() if c.output else Path(run_dir) / "models"
    kept = Path(c.keep_from).expanduser() if c.keep_from else cnn_mod.MODEL_DIR
    return out, kept


def _point_model_card(
    got: PointTrainResult[PointEnsemble],
    n_instances: int,
    seed: int,
    members: int,
    max_points: int,
    **models: str,
) -> dict[str, Any]:
    """The metadata saved with the refiner: its data, the models it reads."""
    return {
        "n_instances": n_instances,
        "seed": seed,
        **models,
        "n_views": got.n_views,
        "n_points": got.n_points,
        "members": members,
        "points_per_member": min(max_points, got.n_points),
        "train_accuracy": got.train_accuracy,
    }


class TrainPerception:
    def __init__(self, config: TrainPerceptionConfig) -> None:
        self.config = config

    def __call__(self, cfg: DictConfig, ctx: RunContext) -> dict[str, Any]:
        import torch

        from graspaff_perception.patches import PatchesConfig
        from graspaff_perception.patches.config import FeaturesConfig
        from graspaff_perception.refine import PointEnsemble
        from graspaff_perception.svm import RbfSvm
        from graspaff_perception.train_cnn import (
            DatasetSpec,
            TrainSettings,
            evaluate,
            load_or_generate,
            model_card,
            object_classes,
            save_model,
            train,
        )
        from graspaff_perception.train_regions import (
            save_region_svm,
            train_region_context,
            train_region_refiner,
            train_region_svm,
        )

        c = self.config
        region_config = PatchesConfig(features=FeaturesConfig(trim_end_bumps=c.trim_end_bumps))
        if c.context and c.refine_instances > 100:
            raise ConfigError(
                f"task.refine_instances={c.refine_instances}: the refiner's instance seeds "
                f"(100..) would reach the context model's (200..); at most 100"
            )
        if c.regions and c.context and not c.refine:
            raise ConfigError(
                "task.regions=true with task.refine=false: the context model would read a new "
                "SVM's scores through a refiner trained on another; set task.regions=false to "
                "keep the SVM in use, or task.refine=true"
            )
        torch.set_num_threads(c.threads)
        out, kept = model_folders(c, ctx.output_dir)
        needs = {
            "regions_svm.npz": (c.refine or c.context) and not c.regions,
            "regions_refine.npz": c.context and not c.refine,
        }
        where = "" if c.keep_from else " (task.keep_from is empty: the package's models)"
        for name, needed in needs.items():
            if needed and not (kept / name).is_file():
                raise ConfigError(
                    f"task.keep_from: no {name} in {kept}{where} to keep (the stage it comes "
                    f"from is not retrained); name a folder holding one, or retrain it"
                )
        result: dict[str, Any] = {"output": str(out)}
        with _progress(ctx, "train_perception") as bar:
            if c.regions:
                t = bar.add_task("region SVM: render + patches", total=None, info="")
                res = train_region_svm(
                    n_instances=c.region_instances,
                    seed=c.seed,
                    config=region_config,
                    progress=lambda i, n: bar.update(t, completed=i, total=n, info=""),
                )
                save_region_svm(
                    res,
                    out / "regions_svm.npz",
                    {"n_instances": c.region_instances, "seed": c.seed},
                )
                result["regions"] = {
                    "n_views": res.n_views,
                    "n_patches": res.n_patches,
                    "train_accuracy": res.train_accuracy,
                }
            svm_path = (out if c.regions else kept) / "regions_svm.npz"
            if c.refine or c.context:
                svm, _ = RbfSvm.load(svm_path)
            if c.refine:
                t = bar.add_task("region refiner: render + points", total=None, info="")
                ref = train_region_refiner(
                    svm,
                    n_instances=c.refine_instances,
                    seed=100 + c.seed,
                    max_points=c.refine_points,
                    members=c.refine_members,
                    config=region_config,
                    progress=lambda i, n: bar.update(t, completed=i, total=n, info=""),
                )
                meta = _point_model_card(
                    ref,
                    c.refine_instances,
                    100 + c.seed,
                    c.refine_members,
                    c.refine_points,
                    svm=svm_path.name,
                )
                ref.model.save(out / "regions_refine.npz", meta)
                result["refine"] = meta
            if c.context:  # on the refiner just trained, else the one kept
                refiner_path = (out if c.refine else kept) / "regions_refine.npz"
                refiner = ref.model if c.refine else PointEnsemble.load(refiner_path)[0]
                t = bar.add_task("region context model: render + points", total=None, info="")
                got = train_region_context(
                    svm,
                    refiner,
                    n_instances=c.context_instances,
                    seed=200 + c.seed,
                    rounds=c.context_rounds,
                    max_depth=c.context_depth,
                    config=region_config,
                    progress=lambda i, n: bar.update(t, completed=i, total=n, info=""),
                )
                meta = {
                    "n_instances": c.context_instances,
                    "seed": 200 + c.seed,
                    "svm": svm_path.name,
                    "refiner": refiner_path.name,
                    "n_views": got.n_views,
                    "n_points": got.n_points,
                    "points": f"those with the refiner's largest probability under "
                    f"{PatchesConfig().models.context_below} among 2000 random points a view",
                    "rounds": c.context_rounds,
                    "max_depth": c.context_depth,
                    "train_accuracy": got.train_accuracy,
                }
                got.model.save(out / "regions_context.npz", meta)
                result["context"] = meta
            if c.cnn:
                train_spec = DatasetSpec(n_episodes=c.n_episodes, views=c.views, seed=c.seed)
                test_spec = DatasetSpec(
                    n_episodes=c.test_episodes, views=1, seed=c.seed + 1, instance_offset=10_000
                )
                data = {}
                for name, spec in (("train", train_spec), ("test", test_spec)):
                    t = bar.add_task(f"CNN images ({name})", total=None, info="")

                    def show(i: int, n: int, t: Any = t) -> None:
                        bar.update(t, completed=i, total=n)

                    data[name] = load_or_generate(spec, progress=show)
                    bar.update(
                        t, completed=len(data[name]["crops"]), total=len(data[name]["crops"])
                    )
                settings = TrainSettings(
                    epochs=c.epochs, width=c.width, seed=c.seed, threads=c.threads
                )
                t = bar.add_task("CNN training", total=None, info="")
                start = time.time()
                model = train(
                    data["train"],
                    settings,
                    progress=lambda i, n, loss: bar.update(
                        t, completed=i, total=n, info=f"loss {loss:.3f}"
                    ),
                )
                seconds = time.time() - start
                ev = evaluate(model, data["test"], crop=settings.crop)
                card = model_card(
                    train_spec,
                    test_spec,
                    settings,
                    ev,
                    len(data["train"]["crops"]),
                    len(data["test"]["crops"]),
                    seconds,
                    object_classes(data["train"]) if settings.object_head else (),
                )
                save_model(model, out / "cnn.pt", card)
                result["cnn"] = {"accuracy": ev["accuracy"], "mean_accuracy": ev["mean_accuracy"]}
        written = {
            name
            for name, on in (
                ("regions_svm.npz", c.regions),
                ("regions_refine.npz", c.refine),
                ("regions_context.npz", c.context),
                ("cnn.pt", c.cnn),
                ("cnn.json", c.cnn),
            )
            if on
        }
        command = " ".join(["graspaff", *sys.argv[1:]])
        result["manifest"] = str(write_manifest(out, command, written))
        atomic_write_text(
            Path(ctx.output_dir) / "train_perception.json", json.dumps(result, indent=1)
        )
        if ctx.console is not None:
            ctx.console.print_json(json.dumps(result))
        return result


# -- eval ------------------------------------------------------------------------------------


#: Eval images: unseen instances (seeds 20 000 + 1000·S + i) and plan seed 500 + S.
EVAL_INSTANCE_OFFSET = 20_000
EVAL_PLAN_SEED = 500


@dataclass
class EvalPerceptionConfig:
    seed: int = 0  # the eval set: plan seed 500 + S, instance seeds 20 000 + 1000·S + i
    n_images: int = 60  # rendered images
    width: int = 640  # the head camera (the main job's 640x480)
    height: int = 480
    max_distractors: int = 3
    n_figure: int = 4  # images in the Fig. 1/6-like figure
    reasoner_labels: bool = True  # top-3 (affordance, region) from cfg.reasoner in the figure


def _nan_to_none(x: float) -> float | None:
    return None if math.isnan(x) else x


def eval_set(seed: int) -> tuple[int, int]:
    """``task.seed=S``'s plan seed and first instance seed."""
    return EVAL_PLAN_SEED + seed, EVAL_INSTANCE_OFFSET + 1000 * seed


def eval_frames(
    n_images: int,
    plan_seed: int,
    instance_offset: int,
    config: EvalPerceptionConfig | None = None,
) -> Iterator[tuple[str, LabelledFrame | None]]:
    """The frames of an eval set, one per planned episode in plan order: the target's class
    and its labelled frame, None when the target was out of view.  Rendered with the eval
    camera and distractors of ``config``; :func:`eval_set` gives ``task.seed``'s seeds."""
    from graspaff_perception.scene_data import Jitter, SceneRenderer, labelled_frames, plan

    c = config or EvalPerceptionConfig()
    renderer = SceneRenderer(c.width, c.height, Jitter(max_distractors=c.max_distractors))
    items = plan(n_images, plan_seed, instance_offset)
    for (_scene, name, _inst), lfs in zip(
        items, labelled_frames(items, plan_seed, renderer), strict=True
    ):
        yield name, (lfs[0] if lfs else None)


def run_regions(impl: Any, frame: CameraFrame) -> tuple[Regions | NoResult, dict[str, Any]]:
    """A ``regions`` implementation's result and its diagnostics (``{}`` from one that has no
    ``run`` method giving them)."""
    if hasattr(impl, "run"):
        got: tuple[Regions | NoResult, dict[str, Any]] = impl.run(frame)
        return got
    return impl(frame), {}


class EvalPerception:
    def __init__(self, config: EvalPerceptionConfig) -> None:
        self.config = config

    def __call__(self, cfg: DictConfig, ctx: RunContext) -> dict[str, Any]:
        from graspaff_perception.train_regions import view_hausdorff

        c = self.config
        seed, n_images = c.seed, c.n_images
        if n_images < 1:
            raise ConfigError(f"task.n_images must be at least 1, got {n_images}")
        perception = ctx.registries["perception"].build(cfg.perception or "cnn")
        regions_impl = ctx.registries["regions"].build(cfg.regions or "patches")
        cat = load_catalogue()
        conf = {a: np.zeros((len(VOCABULARY[a]),) * 2, np.int64) for a in ATTRIBUTES}
        correct = {a: 0 for a in ATTRIBUTES}
        n_labelled = 0
        d3: dict[str, list[float]] = {k: [] for k in CONTEXTS}
        d2: dict[str, list[float]] = {k: [] for k in CONTEXTS}
        failures: dict[str, int] = {}
        figure_items: list[dict[str, Any]] = []
        with _progress(ctx, "eval_perception") as bar:
            t = bar.add_task("render + perceive", total=n_images, info="")
            for name, lf in eval_frames(n_images, *eval_set(seed), c):
                if lf is None:
                    failures["target out of view"] = failures.get("target out of view", 0) + 1
                    bar.update(t, advance=1, info=name)
                    continue
                cls = cat[name]
                frame = with_truth(lf.frame, lf.truth())
                labels = perception(frame)
                if isinstance(labels, NoResult):
                    failures[str(labels)] = failures.get(str(labels), 0) + 1
                else:
                    n_labelled += 1
                    for a in ATTRIBUTES:
                        p, y = labels.best(a), lf.values[a]
                        correct[a] += int(p == y)
                        conf[a][VOCABULARY[a].index(y), VOCABULARY[a].index(p)] += 1
                regions, info = run_regions(regions_impl, frame)
                if isinstance(regions, NoResult):
                    failures[str(regions)] = failures.get(str(regions), 0) + 1
                got = view_hausdorff(lf, regions, info)
                if got is not None:
                    ctx_name = SHAPE_CONTEXT[cls.shape]
                    d3[ctx_name].append(got[0])
                    d2[ctx_name].append(got[1])
                if len(figure_items) < c.n_figure and isinstance(regions, Regions):
                    figure_items.append(
                        {
                            "frame": frame,
                            "regions": regions,
                            "info": info,
                            "labels": labels,
                            "name": name,
                            "values": lf.values,
                        }
                    )
                bar.update(t, advance=1, info=name)
        acc = {a: (correct[a] / n_labelled if n_labelled else 0.0) for a in ATTRIBUTES}
        mean = lambda v: _nan_to_none(float(np.mean(v))) if v else None  # noqa: E731
        rng = np.random.default_rng([seed, 7])
        ci = {}
        for k in CONTEXTS:
            got = bootstrap_ci(d3[k], rng)
            ci[k] = None if got is None else list(got)
        result = {
            "attribute_accuracy": acc,
            "mean_accuracy": float(np.mean(list(acc.values()))),
            "hausdorff": {k: mean(d3[k]) for k in CONTEXTS},
            "hausdorff_2d": {k: mean(d2[k]) for k in CONTEXTS},
            "hausdorff_paper": dict(PAPER_HAUSDORFF),
            "hausdorff_ci95": ci,
            "hausdorff_views": {k: d3[k] for k in CONTEXTS},
            "n_views_per_context": {k: len(d3[k]) for k in CONTEXTS},
            "n_images": n_images,
            "seed": seed,
            "perception": str((cfg.perception or {}).get("name", "cnn")),
            "regions": str((cfg.regions or {}).get("name", "patches")),
            "failures": failures,
        }
        out = Path(ctx.output_dir)
        atomic_write_text(out / RESULT_FILE, json.dumps(result, indent=1) + "\n")
        save_confusion(conf, out / "confusion.png")
        if figure_items:
            top3 = (
                _reasoner_top3(cfg, ctx, [it["labels"] for it in figure_items])
                if c.reasoner_labels
                else None
            )
            save_regions_figure(figure_items, top3, out / "regions_figure.png")
        if ctx.console is not None:
            ctx.console.print_json(json.dumps(result))
        return result


def _reasoner_top3(
    cfg: DictConfig, ctx: RunContext, labels: list[Any]
) -> list[list[tuple[str, int, float]]] | None:
    """Top three (affordance, region, p) per image from cfg.reasoner, or None if unavailable."""
    try:
        from graspaff.data import resolve_worlds

        ds = cfg.dataset
        worlds, _ = resolve_worlds(
            ds.name, ds.path, n_worlds=ds.n_worlds, seed=ds.seed, noise=ds.noise
        )
        reasoner = ctx.registries["reasoner"].build(cfg.reasoner)
        reasoner.fit(
            worlds, [str(a) for a in cfg.features.attributes], np.random.default_rng(int(cfg.seed))
        )
        out = []
        for lab in labels:
            if isinstance(lab, Labels):
                out.append(reasoner.predict(lab).ranked()[:3])
            else:
                out.append([])
        return out
    except Exception as exc:  # the figure still shows the regions
        if ctx.console is not None:
            ctx.console.print(
                f"[yellow]no reasoner labels in the figure:[/] {type(exc).__name__}: {exc}"
            )
        return None


def _png(fig: Any) -> bytes:
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    return buf.getvalue()


def save_confusion(conf: Mapping[str, np.ndarray], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(conf), figsize=(4.2 * len(conf), 4.4))
    for ax, (a, m) in zip(axes, conf.items(), strict=True):
        norm = m / np.maximum(m.sum(axis=1, keepdims=True), 1)
        ax.imshow(norm, cmap="Blues", vmin=0, vmax=1)
        ticks = list(VOCABULARY[a])
        ax.set_xticks(range(len(ticks)), ticks, rotation=60, ha="right", fontsize=7)
        ax.set_yticks(range(len(ticks)), ticks, fontsize=7)
        for (r, col), v in np.ndenumerate(m):
            if v:
                ax.text(
                    col,
                    r,
                    str(v),
                    ha="center",
                    va="center",
                    fontsize=6,
                    color="white" if norm[r, col] > 0.5 else "black",
                )
        acc = np.trace(m) / max(m.sum(), 1)
        ax.set_title(f"{a} ({acc:.0%})", fontsize=9)
        ax.set_xlabel("predicted", fontsize=7)
        ax.set_ylabel("true", fontsize=7)
    fig.tight_layout()
    atomic_write_bytes(path, _png(fig))
    plt.close(fig)


def overlay_regions(
    rgb: np.ndarray, pixels: np.ndarray, labels: np.ndarray, alpha: float = 0.55
) -> np.ndarray:
    img = rgb.astype(np.float64).copy()
    for r in REGION_COLOURS:
        colour = region_colour_255(r)
        sel = pixels[labels == r]
        if len(sel):
            img[sel[:, 0], sel[:, 1]] = (1 - alpha) * img[sel[:, 0], sel[:, 1]] + alpha * np.array(
                colour
            )
    return img.astype(np.uint8)


def save_regions_figure(
    items: list[dict[str, Any]], top3: list[list[tuple[str, int, float]]] | None, path: Path
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    fig, axes = plt.subplots(1, len(items), figsize=(4.6 * len(items), 4.6), squeeze=False)
    for k, (ax, it) in enumerate(zip(axes[0], items, strict=True)):
        frame, info = it["frame"], it["info"]
        rgb = np.asarray(frame.rgb)
        if "pixels" in info and "point_labels" in info:
            img = overlay_regions(rgb, info["pixels"], info["point_labels"])
            pix = info["pixels"]  # zoom on the object (2.5x its box) so the regions are legible
            cy, cx = (pix.min(0) + pix.max(0)) / 2
            half = max(np.ptp(pix, axis=0).max() * 1.25, 40)
            y0, y1 = int(max(cy - half, 0)), int(min(cy + half, rgb.shape[0]))
            x0, x1 = int(max(cx - half * 1.33, 0)), int(min(cx + half * 1.33, rgb.shape[1]))
            img = img[y0:y1, x0:x1]
        else:
            img = rgb
        ax.imshow(img)
        ax.axis("off")
        lab = it["labels"]
        seen = (
            ", ".join(f"{lab.best(a)}" for a in ATTRIBUTES) if isinstance(lab, Labels) else str(lab)
        )
        lines = [f"{it['name']}: {seen}"]
        if top3 is not None and top3[k]:
            lines += [
                f"{i + 1}. ({a}, region {r}) p={p:.2f}" for i, (a, r, p) in enumerate(top3[k])
            ]
        ax.set_title("\n".join(lines), fontsize=8, loc="left")
    handles = [Patch(color=c, label=f"region {r}") for r, c in REGION_COLOURS.items()]
    fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=8)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    atomic_write_bytes(path, _png(fig))
    plt.close(fig)
