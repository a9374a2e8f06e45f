"""Benchmarks of graspaff-perception's stages on this machine's CPU.

    .venv/bin/python benchmarks/bench_perception.py [--repeats 20] [--threads 2] [--json out.json]
        [--markdown]
    .venv/bin/python benchmarks/bench_perception.py --grasp [--seeds 2] [--first-seed 0]
        [--regions truth|patches]
        [--scenes kitchen,dining_room,office] [--classes mug,cup] [--all-regions] [--json out.json]

Timing mode (default):

* CNN per image (``perception=cnn``), target ≤ 20 ms: as run by default (the target found in
  the point cloud by the regions stage's segmentation, then crop + resize + forward), and with
  the crop taken from the simulator's mask (crop + resize + forward only);
* regions per object (``regions=patches``, with and without the simulator's mask), ≤ 200 ms;
* grasp pose per region: ``grasp_pose=antipodal`` (the default, on the ``regions=patches``
  output without the mask, with the PR2's gripper; every region of the object from one fresh
  stage, which builds the object's observed surface once, divided by the regions) ≤ 20 ms,
  and ``grasp_pose=dominant_plane`` ≤ 10 ms.

Frames are the simulator's head-camera frames (640x480, the scene's distractors) for a spread
of catalogue classes; the render time is not counted.  Medians and 90th percentiles in ms.

``--grasp`` mode: execution success of ``grasp_pose=dominant_plane`` poses with the sapien
send, one try per episode, for the 16 robot-test classes x scenes x seeds (the class's first
graspable region, or every graspable region with ``--all-regions``).  The patch is the visible
ground-truth region (``--regions truth``: the head frame's points under the truth region mask)
or the ``regions=patches`` output for that label.  Each episode is then re-initialised (same
seed, same world) and the simulator's ground-truth planner (``grasp_pose_from_points`` on the
full labelled region and surface) is sent once too, for a same-episode comparison.

``--markdown`` prints the summary as the markdown table of ``docs/benchmarks.md`` instead of JSON,
with the date and machine (``--json`` still writes the JSON).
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


def against(ms: list[float], target_ms: float) -> dict[str, float]:
    """The summary, the target and the ratio median / target (below 1 meets it)."""
    out = summary(ms)
    return {**out, "target_ms": target_ms, "ratio": round(out["median_ms"] / target_ms, 2)}


#: timing figure -> its row in the markdown table
TIMING_ROWS = {
    "cnn_per_image": "CNN per image (`perception=cnn`: target found in the cloud, crop, forward)",
    "cnn_per_image_mask": "CNN per image, crop from the simulator's mask (crop and forward only)",
    "regions_per_object_mask": "regions per object, with the simulator's mask",
    "regions_per_object_no_mask": "regions per object, without the mask (`regions=patches`)",
    "antipodal_per_region": "grasp pose per region, `grasp_pose=antipodal`",
    "grasp_pose_per_region": "grasp pose per region, `grasp_pose=dominant_plane`",
}


def timings_markdown(res: dict[str, Any]) -> str:
    """The timing figures as a markdown table: median (p90), target, ratio."""
    from graspaff.markdown import markdown_table, measured_on

    rows = [
        (
            label,
            f"{res[key]['median_ms']:.1f} ms ({res[key]['p90_ms']:.1f} ms)",
            f"≤ {res[key]['target_ms']:g} ms",
            f"{res[key]['ratio']:.2f}",
        )
        for key, label in TIMING_ROWS.items()
        if key in res
    ]
    head = f"{measured_on()}; {len(res['classes'])} scene frames, {res['threads']} threads\n\n"
    return head + markdown_table(("figure", "median (p90)", "target", "ratio"), rows)


def grasp_markdown(res: dict[str, Any]) -> str:
    """The ``--grasp`` summary as markdown tables."""
    from graspaff.markdown import markdown_table, measured_on

    def pct(v: float | None) -> str:
        return "" if v is None else f"{v * 100:.1f} %"

    rows = [
        ("episodes", res["episodes"]),
        (f"success, dominant-plane poses (patch from {res['regions']})", pct(res["success"])),
        ("success, the simulator's planner on the same episodes", pct(res["reference_success"])),
        ("outcomes", ", ".join(f"{k} {v}" for k, v in sorted(res["reasons"].items()))),
    ]
    per_class = [(k, pct(v)) for k, v in res["per_class"].items()]
    return (
        f"{measured_on()}\n\n"
        + markdown_table(("figure", "measured"), rows)
        + "\n\n"
        + markdown_table(("class", "success"), per_class)
    )


def benchmark_frames() -> list[Any]:
    """The timed frames: one head-camera frame (640x480) of each of :data:`CLASSES`, in its
    class's first location's scene, with fixed seeds."""
    from graspaff_perception.scene_data import SceneRenderer

    from graspaff.catalogue import SCENE_OF_LOCATION, load_catalogue

    cat = load_catalogue()
    renderer = SceneRenderer(640, 480)
    rng = np.random.default_rng(0)
    return [
        renderer.render(SCENE_OF_LOCATION[cat[n].locations[0]], n, 10_000 + k, rng)[0].frame
        for k, n in enumerate(CLASSES)
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--json", default="")
    parser.add_argument("--grasp", action="store_true", help="execution-success mode")
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--scenes", default="kitchen,dining_room,office")
    parser.add_argument("--classes", default="")
    parser.add_argument("--regions", default="truth", choices=("truth", "patches"))
    parser.add_argument("--all-regions", action="store_true")
    parser.add_argument("--no-reference", action="store_true", help="skip the GT planner")
    parser.add_argument("--markdown", action="store_true", help="print markdown tables, not JSON")
    args = parser.parse_args()
    warnings.filterwarnings("ignore")
    if args.grasp:
        grasp_benchmark(args)
        return
    import torch

    torch.set_num_threads(args.threads)
    from graspaff_perception.antipodal import Antipodal, AntipodalConfig
    from graspaff_perception.cnn import CnnConfig, CnnPerception
    from graspaff_perception.grasp_pose import DominantPlane, DominantPlaneConfig
    from graspaff_perception.patches import Patches, PatchesConfig
    from graspaff_perception.patches.config import SegmentConfig
    from graspaff_sapien.robots import pr2_spec

    from graspaff.types import GraspScene, GripperPose, Regions

    frames = benchmark_frames()
    cnn = CnnPerception(CnnConfig(threads=args.threads))
    cnn_mask = CnnPerception(CnnConfig(threads=args.threads, use_sim_mask=True))
    masked = Patches(PatchesConfig(segment=SegmentConfig(use_sim_mask=True)))
    unmasked = Patches(PatchesConfig(segment=SegmentConfig(use_sim_mask=False)))
    pose = DominantPlane(DominantPlaneConfig())
    antipodal = Antipodal(AntipodalConfig())
    gripper = pr2_spec().gripper_geometry(np.eye(4))
    res: dict[str, Any] = {
        "threads": args.threads,
        "repeats": args.repeats,
        "classes": list(CLASSES),
    }
    cnn_ms, cnn_mask_ms, reg_ms, reg_nomask_ms, pose_ms, anti_ms = [], [], [], [], [], []
    n_poses = n_pose_ok = n_anti = n_anti_ok = 0
    for f in frames:
        cnn_ms += timed(partial(cnn, f), args.repeats)
        cnn_mask_ms += timed(partial(cnn_mask, f), args.repeats)
        reg_ms += timed(partial(masked, f), max(3, args.repeats // 3))
        reg_nomask_ms += timed(partial(unmasked, f), max(3, args.repeats // 3))
        regions = masked(f)
        if isinstance(regions, Regions):
            for region in regions.regions.values():
                pose_ms += timed(partial(pose, region, f), args.repeats)
                n_poses += 1
                n_pose_ok += isinstance(pose(region, f), GripperPose)
        found = unmasked(f)
        if isinstance(found, Regions):
            scene = GraspScene(found, gripper)
            patches = list(found.regions.values())

            def every_region(
                patches: list[Any] = patches, scene: GraspScene = scene, f: Any = f
            ) -> None:
                stage = Antipodal(AntipodalConfig())  # the object's surface is built once
                for region in patches:
                    stage(region, f, scene)

            anti_ms += [t / len(patches) for t in timed(every_region, args.repeats)]
            n_anti += len(patches)
            n_anti_ok += sum(isinstance(antipodal(r, f, scene), list) for r in patches)
    res["cnn_per_image"] = against(cnn_ms, 20)
    res["cnn_per_image_mask"] = against(cnn_mask_ms, 20)
    res["regions_per_object_mask"] = against(reg_ms, 200)
    res["regions_per_object_no_mask"] = against(reg_nomask_ms, 200)
    res["antipodal_per_region"] = {**against(anti_ms, 20), "poses": n_anti_ok, "regions": n_anti}
    res["grasp_pose_per_region"] = {
        **against(pose_ms, 10),
        "poses": n_pose_ok,
        "regions": n_poses,
    }
    print(timings_markdown(res) if args.markdown else json.dumps(res, indent=1))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=1)


def grasp_benchmark(args: argparse.Namespace) -> None:
    from collections import defaultdict

    from graspaff_perception.frames import finite_cloud
    from graspaff_perception.grasp_pose import DominantPlane, DominantPlaneConfig
    from graspaff_perception.patches import Patches, PatchesConfig
    from graspaff_perception.patches.config import SegmentConfig
    from graspaff_sapien.scenes import Scene, make_scene_config
    from graspaff_sapien.send import SapienSend, SapienSendConfig
    from graspaff_sapien.trials import robot_xy

    from graspaff.catalogue import load_catalogue
    from graspaff.grasping import GraspPoseParams, grasp_pose_from_points
    from graspaff.types import GripperPose, NoResult, Region, Regions

    cat = load_catalogue()
    classes = [
        c for c in cat.robot_test_classes() if not args.classes or c.name in args.classes.split(",")
    ]
    send = SapienSend(SapienSendConfig())
    dominant = DominantPlane(DominantPlaneConfig())
    patches = Patches(PatchesConfig(segment=SegmentConfig(use_sim_mask=True)))
    rows: list[dict[str, Any]] = []
    for scene_name in args.scenes.split(","):
        scene = Scene(
            scene_name,
            make_scene_config(scene_name)(
                objects=[c.name for c in classes], overview_camera=[32, 24]
            ),
        )
        scene.build()
        for cls in classes:
            for region in cls.graspable if args.all_regions else cls.graspable[:1]:
                for seed in range(args.first_seed, args.first_seed + args.seeds):
                    t0 = time.perf_counter()
                    env = scene.initialize(seed, cls.name, region)
                    frame = env.observe()
                    patch: Region | NoResult
                    if args.regions == "truth":
                        assert frame.truth is not None
                        mask = np.asarray(frame.truth.region_mask) == region
                        pts, _ = finite_cloud(frame, mask)
                        patch = Region(region, pts)
                    else:
                        got = patches(frame)
                        patch = (
                            got.regions[region]
                            if isinstance(got, Regions) and region in got.regions
                            else NoResult("regionsFromCloud", "region not found", str(got))
                        )
                    pose = dominant(patch, frame) if isinstance(patch, Region) else patch
                    row: dict[str, Any] = {
                        "scene": scene_name,
                        "class": cls.name,
                        "shape": cls.shape,
                        "region": region,
                        "seed": seed,
                    }
                    if isinstance(pose, GripperPose):
                        kind = "top" if pose.approach[2] < -0.9 else "side"
                        r = send(pose, env)
                        row.update(ok=bool(r.success), reason=r.reason, kind=kind)
                    else:
                        row.update(ok=False, reason=f"no pose: {pose.reason}", kind="none")
                    if not args.no_reference:
                        env = scene.initialize(seed, cls.name, region)
                        ref = grasp_pose_from_points(
                            env.region_points_world(region),
                            env.world.support_top,
                            robot_xy(env),
                            GraspPoseParams.for_gripper(env.gripper()),
                            context=env.surface_context(),
                            region=region,
                        )
                        rr = send(ref, env) if isinstance(ref, GripperPose) else None
                        row["ref_ok"] = bool(rr is not None and rr.success)
                        row["ref_reason"] = rr.reason if rr is not None else "no pose"
                    row["wall_s"] = round(time.perf_counter() - t0, 2)
                    rows.append(row)
                    print(json.dumps(row), flush=True)
    by: dict[str, dict[str, list[bool]]] = defaultdict(lambda: defaultdict(list))
    reasons: dict[str, int] = defaultdict(int)
    for row in rows:
        for key in ("class", "shape", "scene"):
            by[key][row[key]].append(row["ok"])
        reasons[row["reason"]] += 1
    rate = lambda v: round(float(np.mean(v)), 3) if v else None  # noqa: E731
    res = {
        "episodes": len(rows),
        "regions": args.regions,
        "success": rate([r["ok"] for r in rows]),
        "reference_success": (None if args.no_reference else rate([r["ref_ok"] for r in rows])),
        "per_class": {k: rate(v) for k, v in by["class"].items()},
        "per_shape": {k: rate(v) for k, v in by["shape"].items()},
        "per_scene": {k: rate(v) for k, v in by["scene"].items()},
        "reasons": dict(reasons),
        "rows": rows,
    }
    summary = {k: v for k, v in res.items() if k != "rows"}
    print(grasp_markdown(summary) if args.markdown else json.dumps(summary, indent=1))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=1)


if __name__ == "__main__":
    main()
