"""Grasp trials: the 16 robot-test classes x 3 scenes x 5 seeds, ground-truth region and pose.

    .venv/bin/python benchmarks/bench_grasp_trials.py [--seeds 5]
        [--scenes kitchen,dining_room,office] [--classes mug,cup] [--all-regions] [--markdown]

For every episode the grasp region is each of the class's graspable regions in turn when
``--all-regions`` is given, else its first graspable region.  The grasp comes from the
ground-truth patch and the object's labelled surface, with up to ``--attempts`` tries over
alternative candidates (``graspaff_sapien.trials.grasp_region``).  Success is strict: the object
lifted by at least 60 % of the 12 cm lift and still held after the hold period, by pads
touching the target region.  Prints success per class, per shape, per shape x scene, the
attempts used, wall time per episode and physics steps per second (physics only, no rendering);
``--markdown`` prints these summaries as the markdown tables of ``docs/benchmarks.md`` instead,
with the date and machine.
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

import numpy as np
from graspaff_sapien.scenes import Scene, make_scene_config
from graspaff_sapien.send import SapienSend, SapienSendConfig
from graspaff_sapien.trials import grasp_region

from graspaff.catalogue import load_catalogue
from graspaff.markdown import markdown_table, measured_on


def share(v: list[bool]) -> str:
    return f"{np.mean(v) * 100:.1f} % ({sum(v)}/{len(v)})"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--scenes", default="kitchen,dining_room,office")
    ap.add_argument("--classes", default="")
    ap.add_argument("--all-regions", action="store_true")
    ap.add_argument("--attempts", type=int, default=3)
    ap.add_argument("--markdown", action="store_true", help="print the summary as markdown")
    args = ap.parse_args()
    cat = load_catalogue()
    classes = [
        c for c in cat.robot_test_classes() if not args.classes or c.name in args.classes.split(",")
    ]
    send = SapienSend(SapienSendConfig())
    per_class: dict[str, list[bool]] = defaultdict(list)
    per_shape: dict[str, list[bool]] = defaultdict(list)
    per_shape_scene: dict[str, list[bool]] = defaultdict(list)
    per_scene: dict[str, list[bool]] = defaultdict(list)
    n_attempts: dict[int, int] = defaultdict(int)
    reasons: dict[str, int] = defaultdict(int)
    walls, steps, sim_walls = [], 0, 0.0
    for scene_name in args.scenes.split(","):
        scene = Scene(
            scene_name,
            make_scene_config(scene_name)(render=False, objects=[c.name for c in classes]),
        )
        scene.build()
        for cls in classes:
            regions = cls.graspable if args.all_regions else cls.graspable[:1]
            for region in regions:
                for seed in range(args.seeds):
                    t0 = time.perf_counter()
                    env = scene.initialize(seed, cls.name, region)
                    r, _pose = grasp_region(env, region, send, max_attempts=args.attempts)
                    ok, reason = r.success, r.reason
                    steps += int(r.extra.get("steps", 0))
                    sim_walls += float(r.timings_s.get("simulate_all", 0.0))
                    tries = len(r.extra.get("attempts", []))
                    n_attempts[tries] += 1
                    walls.append(time.perf_counter() - t0)
                    per_class[cls.name].append(ok)
                    per_shape[cls.shape].append(ok)
                    per_shape_scene[f"{cls.shape}/{scene_name}"].append(ok)
                    per_scene[scene_name].append(ok)
                    reasons[reason] += 1
                    if not ok or tries > 1:
                        what = [a["reason"] for a in r.extra.get("attempts", [])]
                        print(
                            f"  {'fail' if not ok else 'ok  '} {scene_name} {cls.name} "
                            f"r{region} s{seed}: {reason} tries={what} "
                            f"{r.extra.get('detail', '')}"
                        )
    allv = [x for v in per_class.values() for x in v]
    if args.markdown:
        print(f"\n{measured_on()}; {len(allv)} episodes, seeds 0-{args.seeds - 1}\n")
        rate, wall = float(np.mean(allv)), float(np.mean(walls))
        rows = [
            (
                "strict success (lifted ≥ 7.2 cm, held 0.5 s, by the target region)",
                share(allv),
                "≥ 95 %",
                "met" if rate >= 0.95 else "not met",
            ),
            (
                "wall time per episode, mean (max)",
                f"{wall:.2f} s ({np.max(walls):.2f} s)",
                "≤ 5 s",
                f"{wall / 5:.2f}",
            ),
            (
                "physics steps per second during grasps",
                f"{steps / max(sim_walls, 1e-9):.0f}",
                "",
                "",
            ),
            ("attempts used (episodes)", str(dict(sorted(n_attempts.items()))), "", ""),
        ]
        print(markdown_table(("figure", "measured", "target", "ratio"), rows))
        print(
            "\n"
            + markdown_table(("class", "success"), [(k, share(v)) for k, v in per_class.items()])
        )
        print(
            "\n"
            + markdown_table(
                ("scene", "success"), [(k, share(v)) for k, v in sorted(per_scene.items())]
            )
        )
        return
    print("\nsuccess per class:")
    for name, v in per_class.items():
        print(f"  {name:12s} {np.mean(v) * 100:5.1f}%  ({sum(v)}/{len(v)})")
    for title, table in (
        ("shape", per_shape),
        ("scene", per_scene),
        ("shape/scene context", per_shape_scene),
    ):
        print(f"success per {title}:")
        for name, v in sorted(table.items()):
            print(f"  {name:24s} {np.mean(v) * 100:5.1f}%  ({sum(v)}/{len(v)})")
    print(f"attempts used: {dict(sorted(n_attempts.items()))}")
    print(f"overall {np.mean(allv) * 100:.1f}% of {len(allv)} episodes; reasons {dict(reasons)}")
    print(
        f"wall per episode: mean {np.mean(walls):.2f} s, max {np.max(walls):.2f} s; "
        f"physics {steps / max(sim_walls, 1e-9):.0f} steps/s"
    )


if __name__ == "__main__":
    main()
