"""The perception stages' speed, this checkout against another git revision, in alternating runs.

    .venv/bin/python benchmarks/compare_perception.py --against REV [--rounds 8] [--json out.json]
        [--markdown]

A machine whose speed drifts from one minute to the next (a shared CPU) moves a single
benchmark run by more than a change does.  This script renders the benchmark's frames once
(those of ``bench_perception.py``), checks ``REV`` out in a temporary git worktree, then times
the regions stage (with and without the simulator's mask) and the grasp pose in short
processes that alternate between the two versions, ``--rounds`` times each.  It prints each
round's medians, the medians over the rounds, and the speed-up (the revision's time over this
checkout's; above 1 is faster).  Both versions read the same frames and run the same calls.
``--markdown`` prints the medians and speed-ups as a markdown table instead of JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ("regions_mask_ms", "regions_no_mask_ms", "pose_ms")

#: Run in each version's process: ``python -c TIMER frames.npz``; prints one JSON line.
TIMER = """
import json, sys, time, warnings
import numpy as np
warnings.filterwarnings("ignore")
from graspaff.types import CameraFrame, Regions
from graspaff_perception.grasp_pose import DominantPlane, DominantPlaneConfig
from graspaff_perception.patches import Patches, PatchesConfig
from graspaff_perception.patches.config import SegmentConfig
with np.load(sys.argv[1]) as f:
    frames = [
        CameraFrame(f[f"rgb{i}"], f[f"depth{i}"], f[f"seg{i}"], f[f"k{i}"], f[f"pose{i}"],
                    int(f[f"target{i}"]))
        for i in range(int(f["n"]))
    ]
def median_ms(calls):
    for c in calls:
        c()  # warm-up
    out = []
    for c in calls:
        t = time.perf_counter()
        c()
        out.append(time.perf_counter() - t)
    return float(np.median(out) * 1000)
res = {}
for name, mask in (("regions_mask_ms", True), ("regions_no_mask_ms", False)):
    stage = Patches(PatchesConfig(segment=SegmentConfig(use_sim_mask=mask)))
    res[name] = median_ms([lambda f=f: stage(f) for f in frames])
stage = Patches(PatchesConfig(segment=SegmentConfig(use_sim_mask=True)))
pose = DominantPlane(DominantPlaneConfig())
jobs = [(r, f) for f in frames for out in [stage(f)] if isinstance(out, Regions)
        for r in out.regions.values()]
res["pose_ms"] = median_ms([lambda r=r, f=f: pose(r, f) for r, f in jobs])
print(json.dumps(res))
"""


def python_path(root: Path) -> str:
    """The import path of a checkout: its root and every plugin folder in it."""
    plugins = sorted(p for p in (root / "plugins").glob("*") if p.is_dir())
    return os.pathsep.join(str(p) for p in [root, *plugins])


def save_frames(path: Path) -> None:
    """``bench_perception.py``'s frames as one ``.npz``."""
    from bench_perception import benchmark_frames

    arrays: dict[str, Any] = {}
    frames = benchmark_frames()
    for k, f in enumerate(frames):
        arrays.update(
            {
                f"rgb{k}": f.rgb,
                f"depth{k}": f.depth,
                f"seg{k}": f.segmentation,
                f"k{k}": f.intrinsics,
                f"pose{k}": f.extrinsics,
                f"target{k}": np.array(f.target_id),
            }
        )
    np.savez(path, n=np.array(len(frames)), **arrays)


def time_version(root: Path, frames: Path) -> dict[str, float]:
    """One timing process of the checkout at ``root``."""
    env = dict(os.environ, PYTHONPATH=python_path(root))
    out = subprocess.run(
        [sys.executable, "-c", TIMER, str(frames)],
        env=env,
        cwd=root,
        capture_output=True,
        text=True,
        check=False,
    )
    if out.returncode != 0:
        raise SystemExit(f"timing {root} failed:\n{out.stderr[-2000:]}")
    result: dict[str, float] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


def comparison_markdown(res: dict[str, Any]) -> str:
    """The medians of both versions and the speed-ups as a markdown table."""
    from graspaff.markdown import markdown_table, measured_on

    rev = res["against"]
    labels = {
        "regions_mask_ms": "regions per object, with the simulator's mask",
        "regions_no_mask_ms": "regions per object, without the mask",
        "pose_ms": "grasp pose per region, `grasp_pose=dominant_plane`",
    }
    rows = [
        (
            labels[f],
            f"{res[f]['this']:.1f} ms",
            f"{res[f][rev]:.1f} ms",
            f"{res[f]['speed_up']:.2f}×",
        )
        for f in FIGURES
    ]
    head = f"{measured_on()}; medians over {res['rounds']} alternating rounds\n\n"
    return head + markdown_table(("figure", "this checkout", f"`{rev}`", "speed-up"), rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", required=True, help="git revision to compare with")
    parser.add_argument("--rounds", type=int, default=8)
    parser.add_argument("--json", default="")
    parser.add_argument("--markdown", action="store_true", help="print a markdown table, not JSON")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="graspaff-compare-") as tmp:
        frames, other = Path(tmp) / "frames.npz", Path(tmp) / "worktree"
        save_frames(frames)
        subprocess.run(
            ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(other), args.against],
            check=True,
            capture_output=True,
        )
        try:
            rounds: dict[str, list[dict[str, float]]] = {"this": [], args.against: []}
            for r in range(args.rounds):
                for name, root in ((args.against, other), ("this", ROOT)):
                    rounds[name].append(time_version(root, frames))
                    print(f"round {r + 1} {name}: {rounds[name][-1]}", flush=True)
        finally:
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(other)],
                check=False,
                capture_output=True,
            )
    res: dict[str, Any] = {"against": args.against, "rounds": args.rounds}
    for fig in FIGURES:
        this = float(np.median([x[fig] for x in rounds["this"]]))
        then = float(np.median([x[fig] for x in rounds[args.against]]))
        res[fig] = {"this": round(this, 2), args.against: round(then, 2)}
        res[fig]["speed_up"] = round(then / this, 2)
    print(comparison_markdown(res) if args.markdown else json.dumps(res, indent=1))
    if args.json:  # written whole or not at all
        path = Path(args.json)
        part = path.with_name(path.name + ".part")
        part.write_text(json.dumps(res, indent=1))
        os.replace(part, path)


if __name__ == "__main__":
    main()
