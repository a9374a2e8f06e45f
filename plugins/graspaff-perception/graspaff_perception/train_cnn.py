"""The CNN's image dataset (rendered) and its training and evaluation.

Dataset: head-camera frames of the simulator's own scenes (:mod:`graspaff_perception.scene_data`):
``n_episodes`` episodes cycling through the catalogue classes, each a fresh object instance
(instance seed ``instance_offset + i``: size, proportions, colour, material, texture), in one of
the class's locations (60 %) or any of the seven, with the scene's seeded pose and 0-3
distractors, seen ``views`` times (the rest posture, then head pan/tilt jitter).  Training
instances use seeds ``0..``; held-out ones ``10_000..`` (unseen instances) with another plan
seed (unseen scenes, poses, distractors, cameras).
Datasets are cached as ``.npz`` under ``~/.cache/graspaff/perception`` (atomic writes).
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from graspaff.catalogue import VOCABULARY
from graspaff_perception.cnn import (
    CROP,
    HEADS,
    NET_CROP,
    NET_SCENE,
    AttributeNet,
    crop_box,
    crop_image,
    prepare,
    scene_image,
)
from graspaff_perception.scene_data import Jitter, SceneRenderer, labelled_frames, plan
from graspaff_perception.svm import atomic_write_bytes, atomic_write_text

Progress = Callable[[int, int], None]
DATA_VERSION = "6"


def cache_dir() -> Path:
    root = Path(os.environ.get("GRASPAFF_CACHE", Path.home() / ".cache" / "graspaff"))
    return root / "perception"


@dataclass(frozen=True)
class DatasetSpec:
    n_episodes: int = 600  # scene episodes (one object instance each), classes in turn
    views: int = 3  # frames per episode: the rest posture, then head-jittered
    seed: int = 0  # plan + jitter seed
    instance_offset: int = 0  # instance seeds instance_offset + i
    width: int = 640  # the head camera (the main job's 640x480)
    height: int = 480
    max_distractors: int = 3

    def key(self) -> str:
        text = json.dumps({**asdict(self), "v": DATA_VERSION}, sort_keys=True)
        return hashlib.sha1(text.encode()).hexdigest()[:12]


def generate(
    spec: DatasetSpec,
    classes: Sequence[str] | None = None,
    progress: Progress | None = None,
    renderer: SceneRenderer | None = None,
) -> dict[str, np.ndarray]:
    """Render ``spec`` in the simulator's scenes; crops, scene images and labels."""
    renderer = renderer or SceneRenderer(
        spec.width, spec.height, Jitter(max_distractors=spec.max_distractors)
    )
    items = plan(spec.n_episodes, spec.seed, spec.instance_offset, classes)
    crops: list[np.ndarray] = []
    scenes: list[np.ndarray] = []
    objects: list[str] = []
    labels: dict[str, list[int]] = {a: [] for a in HEADS}
    for done, lfs in enumerate(labelled_frames(items, spec.seed, renderer, spec.views), 1):
        for lf in lfs:
            f = lf.frame
            box = crop_box(f.segmentation == f.target_id)
            if box is None:
                continue
            crops.append(crop_image(f.rgb, box))
            scenes.append(scene_image(f.rgb))
            for a in HEADS:
                labels[a].append(VOCABULARY[a].index(lf.values[a]))
            objects.append(lf.object_name)
        if progress:
            progress(done, len(items))
    return {
        "crops": np.stack(crops),
        "scenes": np.stack(scenes),
        **{f"y_{a}": np.array(v, np.int64) for a, v in labels.items()},
        "objects": np.array(objects),
    }


def load_or_generate(spec: DatasetSpec, progress: Progress | None = None) -> dict[str, np.ndarray]:
    path = cache_dir() / f"images-{spec.key()}.npz"
    if path.exists():
        with np.load(path, allow_pickle=False) as f:
            return {k: f[k] for k in f.files}
    data = generate(spec, progress=progress)
    buf = io.BytesIO()
    np.savez_compressed(buf, **data)  # type: ignore[arg-type]
    atomic_write_bytes(path, buf.getvalue())
    return data


@dataclass
class TrainSettings:
    epochs: int = 12
    batch: int = 64
    lr: float = 3e-3
    weight_decay: float = 1e-4
    width: int = 16
    crop: int = NET_CROP  # crop side the network sees
    object_head: bool = True  # auxiliary head over the object classes
    seed: int = 0
    threads: int = 2


def object_classes(data: dict[str, np.ndarray]) -> list[str]:
    """The auxiliary head's classes: the object classes of the training data, sorted."""
    return sorted({str(o) for o in data["objects"]})


def _augment(
    crops: torch.Tensor, scenes: torch.Tensor, g: torch.Generator
) -> tuple[torch.Tensor, torch.Tensor]:
    n = crops.shape[0]
    flip = torch.rand(n, generator=g) < 0.5
    crops = torch.where(flip[:, None, None, None], crops.flip(3), crops)
    gain = 1 + 0.15 * (torch.rand(n, 1, 1, 1, generator=g) - 0.5)
    bias = 0.1 * (torch.rand(n, 1, 1, 1, generator=g) - 0.5)
    crops = (crops * gain + bias).clamp(-1, 1)
    # small random translation of the crop (detection jitter)
    dx, dy = (int(v) for v in torch.randint(-3, 4, (2,), generator=g))
    crops = torch.roll(crops, shifts=(dy, dx), dims=(2, 3))
    sgain = 1 + 0.15 * (torch.rand(n, 1, 1, 1, generator=g) - 0.5)
    return crops, (scenes * sgain).clamp(-1, 1)


def train(
    data: dict[str, np.ndarray],
    settings: TrainSettings,
    progress: Callable[[int, int, float], None] | None = None,
) -> AttributeNet:
    torch.manual_seed(settings.seed)
    torch.set_num_threads(settings.threads)
    g = torch.Generator().manual_seed(settings.seed)
    objects = object_classes(data) if settings.object_head else []
    model = AttributeNet(settings.width, len(objects))
    crops, scenes = prepare(data["crops"], data["scenes"], settings.crop)
    ys = {a: torch.from_numpy(data[f"y_{a}"]) for a in HEADS}
    if objects:
        index = {o: i for i, o in enumerate(objects)}
        ys["object"] = torch.tensor([index[str(o)] for o in data["objects"]])
    n = crops.shape[0]
    steps = settings.epochs * ((n + settings.batch - 1) // settings.batch)
    opt = torch.optim.AdamW(model.parameters(), lr=settings.lr, weight_decay=settings.weight_decay)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=settings.lr, total_steps=steps)
    loss_fn = nn.CrossEntropyLoss(label_smoothing=0.05)
    step = 0
    for _ in range(settings.epochs):
        model.train()
        order = torch.randperm(n, generator=g)
        for i in range(0, n, settings.batch):
            idx = order[i : i + settings.batch]
            c, s = _augment(crops[idx], scenes[idx], g)
            out = model(c, s)
            loss = sum((loss_fn(out[a], ys[a][idx]) for a in ys), torch.zeros(()))
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            step += 1
            if progress:
                progress(step, steps, float(loss.detach()))
    model.eval()
    return model


def evaluate(
    model: AttributeNet,
    data: dict[str, np.ndarray],
    batch: int = 256,
    crop: int = NET_CROP,
    flip: bool = False,
) -> dict[str, Any]:
    """Accuracy per attribute and confusion matrices (rows truth, columns prediction)."""
    preds: dict[str, list[np.ndarray]] = {a: [] for a in HEADS}
    model.eval()
    with torch.inference_mode():
        for i in range(0, len(data["crops"]), batch):
            x = prepare(data["crops"][i : i + batch], data["scenes"][i : i + batch], crop)
            out = model.scores(*x, flip=flip)
            for a in HEADS:
                preds[a].append(out[a].argmax(1).numpy())
    acc, conf = {}, {}
    for a in HEADS:
        p, y = np.concatenate(preds[a]), data[f"y_{a}"]
        acc[a] = float((p == y).mean())
        k = len(VOCABULARY[a])
        m = np.zeros((k, k), np.int64)
        np.add.at(m, (y, p), 1)
        conf[a] = m
    return {"accuracy": acc, "mean_accuracy": float(np.mean(list(acc.values()))), "confusion": conf}


def save_model(model: AttributeNet, path: Path, card: dict[str, Any]) -> None:
    buf = io.BytesIO()
    torch.save(model.state_dict(), buf)
    atomic_write_bytes(path, buf.getvalue())
    atomic_write_text(path.with_suffix(".json"), json.dumps(card, indent=2) + "\n")


def model_card(
    train_spec: DatasetSpec,
    test_spec: DatasetSpec,
    settings: TrainSettings,
    result: dict[str, Any],
    n_train: int,
    n_test: int,
    seconds: float,
    objects: Sequence[str] = (),
) -> dict[str, Any]:
    return {
        "model": "AttributeNet (ResNet-style, trained from scratch)",
        "width": settings.width,
        "data_source": (
            "graspaff_sapien scenes (all 7 locations): Scene.initialize(seed, object) + "
            "env.observe() head-camera frames and their truth"
        ),
        "input": {"crop_stored": CROP, "crop_net": settings.crop, "scene_net": list(NET_SCENE)},
        "classes": {**{a: list(VOCABULARY[a]) for a in HEADS}, "object": list(objects)},
        "data_version": DATA_VERSION,  # of the rendered frames (the dataset cache's key)
        "train_data": {**asdict(train_spec), "n_images": n_train},
        "test_data": {**asdict(test_spec), "n_images": n_test},
        "training": asdict(settings),
        "accuracy_unseen_instances": result["accuracy"],
        "mean_accuracy_unseen_instances": result["mean_accuracy"],
        "train_seconds": round(seconds, 1),
        "created": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "command": "graspaff task=train_perception",
    }
