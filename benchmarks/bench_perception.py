"""Benchmarks of graspaff-perception's stages on this machine's CPU.

    .venv/bin/python benchmarks/bench_perception.py [--repeats 20] [--threads 2] [--json out.json]

* CNN inference per image (``perception=cnn``: crop + resize + forward), target ≤ 20 ms;
* regions per object (``regions=patches``, with and without the simulator's mask), ≤ 200 ms;
* grasp pose per region (``grasp_pose=dominant_plane``), ≤ 10 ms.

Frames are rendered in SAPIEN (320x240 head camera, one distractor) for a spread of catalogue
classes; the render time is not counted.  Medians and 90th percentiles in milliseconds.
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np

CLASSES = ("mug", "bottle", "knife", "box", "ball", "teddy_bear", "book", "scissors", "bowl", "pen")


def timed(fn: Callable[[], Any], repeats: int) -> list[float]:
    fn()  # warm-up
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t) * 1000)
    return out


def summary(ms: list[float]) -> dict[str, float]:
    return {
        "median_ms": round(float(np.median(ms)), 2),
        "p90_ms": round(float(np.percentile(ms, 90)), 2),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--json", default="")
    args = parser.parse_args()
    warnings.filterwarnings("ignore")
    import torch

    torch.set_num_threads(args.threads)
    from graspaff_perception.cnn import CnnConfig, CnnPerception
    from graspaff_perception.grasp_pose import DominantPlane, DominantPlaneConfig
    from graspaff_perception.patches import Patches, PatchesConfig
    from graspaff_perception.render import Studio

    from graspaff.types import GripperPose, Regions

    studio = Studio(320, 240)
    rng = np.random.default_rng(0)
    frames = [
        studio.render(n, 10_000 + k, rng, n_distractors=1, distractor_pool=list(CLASSES)).frame
        for k, n in enumerate(CLASSES)
    ]
    cnn = CnnPerception(CnnConfig(threads=args.threads))
    masked = Patches(PatchesConfig(use_sim_mask=True))
    unmasked = Patches(PatchesConfig(use_sim_mask=False))
    pose = DominantPlane(DominantPlaneConfig())
    res: dict[str, Any] = {
        "threads": args.threads,
        "repeats": args.repeats,
        "classes": list(CLASSES),
    }
    cnn_ms, reg_ms, reg_nomask_ms, pose_ms = [], [], [], []
    n_poses = n_pose_ok = 0
    for f in frames:
        cnn_ms += timed(partial(cnn, f), args.repeats)
        reg_ms += timed(partial(masked, f), max(3, args.repeats // 3))
        reg_nomask_ms += timed(partial(unmasked, f), max(3, args.repeats // 3))
        regions = masked(f)
        if isinstance(regions, Regions):
            for region in regions.regions.values():
                pose_ms += timed(partial(pose, region, f), args.repeats)
                n_poses += 1
                n_pose_ok += isinstance(pose(region, f), GripperPose)
    res["cnn_per_image"] = {**summary(cnn_ms), "target_ms": 20}
    res["regions_per_object_mask"] = {**summary(reg_ms), "target_ms": 200}
    res["regions_per_object_no_mask"] = {**summary(reg_nomask_ms), "target_ms": 200}
    res["grasp_pose_per_region"] = {
        **summary(pose_ms),
        "target_ms": 10,
        "poses": n_pose_ok,
        "regions": n_poses,
    }
    print(json.dumps(res, indent=1))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=1)


if __name__ == "__main__":
    main()
