"""``task=grasp_episode``: one simulated grasp with a ground-truth region.

``graspaff task=grasp_episode +scene=kitchen object=mug task.region=3 seed=0`` builds the scene,
places the object (``task.region`` defaults to the class's first graspable one), computes a
grasp pose from the ground-truth patch and the object's labelled surface
(:func:`graspaff_sapien.trials.grasp_region`: candidates, retries), executes it with
the ``send`` stage and writes ``head.png``, ``overview.png`` (the regions colour-coded, the target
strongest, with a caption, the outcome and a legend of the regions) and
``episode.json`` into the run directory (each atomically).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from graspaff.catalogue import REGIONS
from graspaff.data import write_atomic
from graspaff.figures import REGION_COLOURS, overview_figure, region_colour_255
from graspaff.pipeline import build_scene, robot_and_ik, send_node
from graspaff.registry import ConfigError, RunContext
from graspaff.types import NoResult
from graspaff_sapien.trials import grasp_region


@dataclass
class GraspEpisodeConfig:
    """``task=grasp_episode``."""

    region: int | None = None  # the ground-truth region to grasp (null: the first graspable)
    images: bool = True  # write head.png / overview.png (needs rendering)
    max_attempts: int = 3  # grasp tries over alternative candidates (see trials.grasp_region)


def write_png(path: Path, rgb: np.ndarray) -> None:
    import cv2

    ok, buf = cv2.imencode(".png", np.ascontiguousarray(rgb[..., ::-1]))
    if not ok:  # pragma: no cover
        raise RuntimeError(f"could not encode {path}")
    write_atomic(path, buf.tobytes())


def overview_image(env: Any, region: int) -> np.ndarray:
    """The third-person view with the target's regions tinted (the target region strongest)."""
    frame = env.overview()
    rgb = frame.rgb.astype(np.float64)
    regions = env.region_map()
    for r in REGION_COLOURS:
        mask = regions == r
        alpha = 0.75 if r == region else 0.25
        rgb[mask] = (1 - alpha) * rgb[mask] + alpha * np.asarray(region_colour_255(r), float)
    return np.clip(rgb, 0, 255).astype(np.uint8)


def run_episode(
    cfg: Any, ctx: RunContext, task_cfg: GraspEpisodeConfig | None = None
) -> dict[str, Any]:
    task_cfg = task_cfg or GraspEpisodeConfig()
    regs = ctx.registries
    t_start = time.perf_counter()
    send_cfg = send_node(cfg, Path(ctx.output_dir), regs)
    send_name = send_cfg["name"]
    send = regs["send"].build(send_cfg)
    scene_name = str(cfg.scene.name)
    robot_spec, ik = robot_and_ik(cfg, regs)
    seed = int(cfg.seed)
    object_name = cfg.object
    region = task_cfg.region
    t0 = time.perf_counter()
    scene = build_scene(regs, cfg.scene, robot_spec, ik)
    t_build = time.perf_counter() - t0
    t0 = time.perf_counter()
    env = scene.initialize(seed, object_name, None if region is None else int(region))
    t_init = time.perf_counter() - t0
    region = env.region
    out = Path(ctx.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    images = bool(task_cfg.images) and env.world.render
    if images:
        write_png(out / "head.png", env.observe().rgb)
    t_head = time.perf_counter() - t0
    result, pose = grasp_region(env, int(region), send, max_attempts=task_cfg.max_attempts)
    t0 = time.perf_counter()
    if images:
        overview_figure(
            overview_image(env, region),
            out / "overview.png",
            env.model.cls.regions,
            int(region),
            title=f"{env.model.name} in the {scene_name}, region {region} "
            f"({env.model.cls.regions[int(region)]}), {env.world.spec.name}, seed {seed}",
            outcome=(
                f"held (lifted {result.lift_height_m:.3f} m)"
                if result.success
                else f"failed: {result.reason}"
            ),
        )
    t_over = time.perf_counter() - t0
    timings = {
        "build": t_build,
        "initialize": t_init,
        "head_render": t_head,
        **{k: float(v) for k, v in result.timings_s.items()},
        "overview_render": t_over,
        "total": time.perf_counter() - t_start,
    }
    episode = {
        "object": env.model.name,
        "scene": scene_name,
        "robot": env.world.spec.name,
        "region": int(region),
        "region_name": env.model.cls.regions[int(region)],
        "seed": seed,
        "send": send_name,
        "success": bool(result.success),
        "reason": result.reason,
        "lift_height_m": float(result.lift_height_m),
        "contact_region": result.contact_region,
        "timings_s": timings,
        "detail": str(result.extra.get("detail", "")),
        "grasp_pose": None if isinstance(pose, NoResult) else pose.as_dict(),
        "steps": result.extra.get("steps"),
        "attempts": result.extra.get("attempts", []),
        "material": env.model.material,
        "texture": env.model.texture,
    }
    write_atomic(out / "episode.json", json.dumps(episode, indent=2))
    if ctx.console is not None:
        ctx.console.print(
            f"grasp_episode {scene_name}/{env.model.name} region {region}: "
            f"{'success' if result.success else 'failure'} ({result.reason}), "
            f"lift {result.lift_height_m:.3f} m -> {out}"
        )
    return episode


def make_grasp_episode(config: GraspEpisodeConfig) -> Any:
    if config.region is not None and config.region not in REGIONS:
        raise ConfigError(f"task.region={config.region!r}: expected one of {list(REGIONS)} or null")

    def run(cfg: Any, ctx: RunContext) -> dict[str, Any]:
        return run_episode(cfg, ctx, config)

    return run
