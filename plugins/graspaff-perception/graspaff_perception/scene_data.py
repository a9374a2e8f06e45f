"""Labelled head-camera frames from the simulator plugin's own scenes.

The training and evaluation images of the perception stages are the frames the robot sees at
run time: ``graspaff_sapien.scenes.Scene`` (the seven locations, their furniture, supports and
lights), ``initialize(seed, object)`` (the object instance built from ``seed``, its seeded pose
on the support, distractors) and ``env.observe()`` (the PR2 head camera; the frame's ``truth``
carries the attribute values and the target's per-pixel grasp regions).  Nothing is rendered
here: there is no second renderer to keep in step with the simulator.

Variation on top of what ``initialize`` randomises (instance, pose, yaw, distractor classes):
the number of distractors (0-3) and, for the extra views of an episode, a small camera jitter
of the PR2's head pan/tilt joints, since ``SceneConfig`` has no camera jitter of its own.
(Building an episode's physics world costs ~0.7 s; an extra view ~0.05 s.)
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from graspaff.catalogue import SCENE_LOCATIONS, SCENE_OF_LOCATION, load_catalogue
from graspaff.types import CameraFrame, FloatArray, Truth

SCENES: tuple[str, ...] = tuple(SCENE_LOCATIONS)  # scene names (office, kitchen, dining_room...)


@dataclass(frozen=True)
class LabelledFrame:
    """A head-camera frame and its ground truth."""

    frame: CameraFrame
    values: Mapping[str, str]  # shape, material, texture, category, location
    object_name: str
    region_mask: npt.NDArray[np.int8]  # (H, W) region 1-3 of the target's pixels, 0 elsewhere
    object_pose: FloatArray  # (4, 4) object-to-world
    extra: Mapping[str, Any] = field(default_factory=dict)

    def truth(self) -> Truth:
        return Truth(
            object=self.object_name,
            scene=self.extra.get("scene"),
            values=dict(self.values),
            region_mask=self.region_mask,
            object_pose=self.object_pose,
        )


@dataclass
class Jitter:
    """Uniform half-ranges of the head-camera jitter and the most distractors."""

    head_pan: float = 0.08  # rad
    head_tilt: float = 0.06  # rad
    max_distractors: int = 3


class SceneRenderer:
    """Renders labelled frames in the simulator's scenes (one ``Scene`` per location, reused)."""

    def __init__(self, width: int = 640, height: int = 480, jitter: Jitter | None = None) -> None:
        self.width, self.height = width, height
        self.jitter = jitter if jitter is not None else Jitter()
        self._scenes: dict[str, Any] = {}

    def scene(self, name: str) -> Any:
        if name not in self._scenes:
            from graspaff_sapien.scenes import Scene, make_scene_config

            cfg = make_scene_config(name)(
                head_camera=[self.width, self.height], overview_camera=[32, 24], render=True
            )
            self._scenes[name] = Scene(name, cfg)
        return self._scenes[name]

    def _look(self, env: Any, rng: np.random.Generator) -> None:
        """Jitter the head camera: offset the PR2's head pan/tilt joints from their rest."""
        robot = env.world.robot
        names = [j.get_name() for j in robot.get_active_joints()]
        q = np.asarray(robot.get_qpos(), dtype=np.float32).copy()
        j = self.jitter
        for joint, half in (("head_pan_joint", j.head_pan), ("head_tilt_joint", j.head_tilt)):
            if joint in names:
                q[names.index(joint)] += float(rng.uniform(-half, half))
        robot.set_qpos(q)

    def render(
        self,
        scene_name: str,
        object_name: str,
        seed: int,
        rng: np.random.Generator,
        views: int = 1,
    ) -> list[LabelledFrame]:
        """``views`` frames of ``object_name`` (instance ``seed``) in ``scene_name``: the first
        from the robot's rest posture (what the main job sees), the others with the head
        jittered.  Frames where the target is (almost) out of view are left out."""
        scene = self.scene(scene_name)
        scene.config.distractors = int(rng.integers(self.jitter.max_distractors + 1))
        env = scene.initialize(int(seed), object_name)
        pose = env.object_pose()
        out = []
        for v in range(views):
            if v:
                self._look(env, rng)
            frame = env.observe()
            if int((np.asarray(frame.segmentation) == frame.target_id).sum()) < 30:
                continue
            truth = frame.truth
            if truth is None or truth.values is None or truth.region_mask is None:
                raise ValueError(f"the {scene_name} scene's frames carry no values and region mask")
            out.append(
                LabelledFrame(
                    frame,
                    dict(truth.values),
                    object_name,
                    np.asarray(truth.region_mask, np.int8),
                    pose,
                    {"instance_seed": int(seed), "scene": scene_name, "view": v},
                )
            )
        return out


def plan(
    n_images: int,
    seed: int,
    instance_offset: int,
    classes: Sequence[str] | None = None,
    own_location: float = 0.6,
) -> list[tuple[str, str, int]]:
    """``(scene, class, instance seed)`` for ``n_images`` frames: the classes in turn (balanced
    attributes), the scene one of the class's own locations with probability ``own_location``
    and any of the seven otherwise (so the location is read from the room, not the object)."""
    cat = load_catalogue()
    names = list(classes or cat)
    rng = np.random.default_rng([seed, 3])
    out = []
    for i in range(n_images):
        name = names[i % len(names)]
        own = [SCENE_OF_LOCATION[loc] for loc in cat[name].locations]
        scene = str(rng.choice(own)) if rng.random() < own_location else str(rng.choice(SCENES))
        out.append((scene, name, instance_offset + i))
    return out


def labelled_frames(
    items: Sequence[tuple[str, str, int]],
    seed: int,
    renderer: SceneRenderer | None = None,
    views: int = 1,
) -> Iterator[list[LabelledFrame]]:
    """The frames of every planned episode (a list per episode, possibly empty)."""
    renderer = renderer or SceneRenderer()
    rng = np.random.default_rng([seed, 5])
    for scene, name, inst in items:
        yield renderer.render(scene, name, inst, rng, views)
