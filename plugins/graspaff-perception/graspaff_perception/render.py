"""Rendering labelled views of catalogue objects in SAPIEN (CPU, lavapipe) for training and
evaluating the perception stages.

The object models, their region-labelled parts and their appearance come from
``graspaff_sapien.objects`` (the simulator plugin).  A :class:`Studio` holds one SAPIEN scene
with a support surface, walls and furniture-like blocks coloured after a location (the scene
look), lights and a head camera; :meth:`Studio.render` places an object (and distractors),
jitters light and camera, and returns a :class:`LabelledFrame`: the :class:`CameraFrame` plus
its ground truth (attribute values, per-pixel grasp-region labels of the target).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import numpy as np
import numpy.typing as npt

from graspaff.catalogue import SCENE_LOCATIONS
from graspaff.types import CameraFrame, FloatArray

#: What a location looks like in the studio (table, floor, wall colours; furniture blocks).
#: Used only until the simulator plugin's scenes are available (see :func:`scene_look`).
LOOKS: Mapping[str, dict[str, Any]] = {
    "office": {
        "table": (0.55, 0.55, 0.58),
        "wall": (0.85, 0.87, 0.9),
        "floor": (0.3, 0.32, 0.38),
        "blocks": [((0.2, 0.2, 0.25), (0.5, 0.4, 0.9))],
    },
    "kitchen": {
        "table": (0.9, 0.9, 0.86),
        "wall": (0.95, 0.85, 0.6),
        "floor": (0.6, 0.6, 0.62),
        "blocks": [((0.85, 0.85, 0.9), (0.6, 0.6, 0.9))],
    },
    "diningroom": {
        "table": (0.45, 0.25, 0.12),
        "wall": (0.8, 0.3, 0.25),
        "floor": (0.5, 0.35, 0.2),
        "blocks": [((0.4, 0.22, 0.1), (0.5, 0.5, 1.0))],
    },
    "bedroom": {
        "table": (0.75, 0.65, 0.5),
        "wall": (0.6, 0.7, 0.95),
        "floor": (0.55, 0.45, 0.35),
        "blocks": [((0.95, 0.95, 0.98), (1.2, 0.6, 0.45))],
    },
    "bathroom": {
        "table": (0.95, 0.95, 0.97),
        "wall": (0.55, 0.85, 0.85),
        "floor": (0.85, 0.85, 0.9),
        "blocks": [((0.9, 0.95, 0.95), (0.4, 0.4, 0.8))],
    },
    "livingroom": {
        "table": (0.3, 0.2, 0.15),
        "wall": (0.9, 0.8, 0.65),
        "floor": (0.4, 0.3, 0.25),
        "blocks": [((0.3, 0.45, 0.3), (1.4, 0.6, 0.7))],
    },
    "closet": {
        "table": (0.8, 0.7, 0.55),
        "wall": (0.45, 0.4, 0.5),
        "floor": (0.35, 0.3, 0.3),
        "blocks": [((0.6, 0.5, 0.4), (0.5, 0.5, 1.8))],
    },
}
LOCATIONS: tuple[str, ...] = tuple(SCENE_LOCATIONS.values())


@dataclass(frozen=True)
class LabelledFrame:
    """A rendered frame and its ground truth."""

    frame: CameraFrame
    values: Mapping[str, str]  # shape, material, texture, category, location
    object_name: str
    region_mask: npt.NDArray[np.int8]  # (H, W) region 1-3 of the target's pixels, 0 elsewhere
    object_pose: FloatArray  # (4, 4) object-to-world
    extra: Mapping[str, Any] = field(default_factory=dict)

    def truth(self) -> dict[str, Any]:
        return {
            "values": dict(self.values),
            "object": self.object_name,
            "region_mask": self.region_mask,
            "object_pose": self.object_pose,
            **self.extra,
        }


def import_sapien() -> Any:
    """``import sapien`` without its dependencies' deprecation warnings (pinocchio's hppfcl
    shim warns on import, and the test suite turns warnings into errors)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        import sapien
    return sapien


def _flat(mesh: Any) -> tuple[Any, npt.NDArray[np.uint32], Any]:
    """Un-indexed vertices with face normals (flat shading for the convex parts)."""
    faces = np.asarray(mesh.faces)
    v = np.asarray(mesh.vertices, dtype=np.float32)[faces].reshape(-1, 3)
    n = np.repeat(np.asarray(mesh.face_normals, dtype=np.float32), 3, axis=0)
    tri = np.arange(len(v), dtype=np.uint32).reshape(-1, 3)
    return v, tri, n


@cache
def _noise_texture(kind: str, seed: int) -> Any:
    sapien = import_sapien()
    rng = np.random.default_rng(seed)
    size = 64
    if kind == "speckle":
        img = np.ones((size, size, 4), np.float32)
        dots = rng.random((size, size)) < 0.25
        img[dots, :3] = rng.choice([0.35, 1.6], size=(int(dots.sum()), 1))
    else:  # noise
        img = np.ones((size, size, 4), np.float32)
        img[..., :3] = 1.0 + rng.normal(0, 0.25, (size, size, 1))
    img = np.clip(img, 0, 1.0).astype(np.float32)
    return sapien.render.RenderTexture2D(img, "R32G32B32A32Sfloat", filter_mode="nearest")


def material_for(style: Any) -> Any:
    """A SAPIEN RenderMaterial from a ``graspaff_sapien.objects.RenderStyle``."""
    sapien = import_sapien()
    mat = sapien.render.RenderMaterial(
        base_color=[*style.color, style.alpha],
        roughness=style.roughness,
        metallic=style.metallic,
        specular=style.specular,
        transmission=style.transmission,
    )
    if style.speckle > 0:
        mat.base_color_texture = _noise_texture("speckle", 0)
    elif style.noise > 0:
        mat.base_color_texture = _noise_texture("noise", 1)
    return mat


def _uvs(v: FloatArray, scale: float = 40.0) -> FloatArray:
    """Tri-planar-ish UVs so textures tile at ~2.5 cm."""
    return np.asarray(np.stack([v[:, 0] + v[:, 2], v[:, 1] + 0.5 * v[:, 2]], 1) * scale, np.float32)


class Studio:
    """One SAPIEN scene reused for many labelled renders."""

    def __init__(self, width: int = 160, height: int = 120, fovy_deg: float = 45.0) -> None:
        sapien = import_sapien()
        self.sapien = sapien
        self.scene = sapien.Scene()
        self.width, self.height = width, height
        self.camera = self.scene.add_camera("head", width, height, np.deg2rad(fovy_deg), 0.02, 10.0)
        self._room: list[Any] = []
        self._objects: list[Any] = []
        self._lights: list[Any] = []
        self._location: str | None = None
        self._models: dict[tuple[Any, ...], Any] = {}

    def model(
        self, name: str, seed: int, material: str | None = None, texture: str | None = None
    ) -> Any:
        """``graspaff_sapien.objects.build_object`` with a small cache (models are reused
        across views; building one costs ~0.2 s)."""
        from graspaff_sapien.objects import build_object

        key = (name, seed, material, texture)
        if key not in self._models:
            if len(self._models) >= 256:
                self._models.pop(next(iter(self._models)))
            self._models[key] = build_object(name, seed, material=material, texture=texture)
        return self._models[key]

    # -- scene dressing --------------------------------------------------------------------
    def _static_box(self, half: Sequence[float], pos: Sequence[float], color: Any) -> Any:
        b = self.scene.create_actor_builder()
        b.add_box_visual(
            half_size=list(half),
            material=self.sapien.render.RenderMaterial(base_color=[*color, 1.0], roughness=0.8),
        )
        a = b.build_static()
        a.set_pose(self.sapien.Pose(list(pos)))
        return a

    def set_location(self, location: str, rng: np.random.Generator) -> None:
        for a in self._room:
            self.scene.remove_actor(a)
        look = LOOKS[location]
        jit = lambda c: np.clip(np.asarray(c) + rng.normal(0, 0.03, 3), 0, 1)  # noqa: E731
        self._room = [
            self._static_box([0.45, 0.6, 0.02], [0.0, 0.0, -0.02], jit(look["table"])),
            self._static_box([3.0, 3.0, 0.01], [0.0, 0.0, -0.75], jit(look["floor"])),
            self._static_box([0.01, 3.0, 1.5], [1.6, 0.0, 0.0], jit(look["wall"])),
            self._static_box([3.0, 0.01, 1.5], [0.0, 1.8, 0.0], jit(look["wall"])),
            self._static_box([3.0, 0.01, 1.5], [0.0, -1.8, 0.0], jit(look["wall"])),
        ]
        for color, half in look["blocks"]:
            y = float(rng.choice([-1, 1])) * rng.uniform(0.9, 1.3)
            self._room.append(
                self._static_box(
                    [h / 2 for h in half],
                    [rng.uniform(0.6, 1.2), y, -0.75 + half[2] / 2],
                    jit(color),
                )
            )
        self._location = location

    def _set_lights(self, rng: np.random.Generator) -> None:
        for light in self._lights:
            self.scene.remove_light(light)
        amb = rng.uniform(0.25, 0.5)
        self.scene.set_ambient_light([amb] * 3)
        d = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), -1.0])
        self._lights = [self.scene.add_directional_light(d, [rng.uniform(0.5, 1.0)] * 3)]
        self._lights.append(
            self.scene.add_point_light(
                [rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), 1.2], [rng.uniform(0.2, 0.8)] * 3
            )
        )

    def add_model(self, model: Any, pose: FloatArray) -> tuple[Any, dict[int, int]]:
        """Add an ``ObjectModel`` as a kinematic actor; return it and visual id → region."""
        sapien = self.sapien
        entity = sapien.Entity()
        body = sapien.render.RenderBodyComponent()
        mat = material_for(model.style)
        shapes = []
        for part in model.parts:
            v, tri, n = _flat(part.mesh)
            shape = sapien.render.RenderShapeTriangleMesh(v, tri, n, _uvs(v), mat)
            body.attach(shape)
            shapes.append((shape, part.region))
        entity.add_component(body)
        entity.set_pose(sapien.Pose(pose))
        self.scene.add_entity(entity)
        ids = {int(s.per_scene_id): r for s, r in shapes}
        self._objects.append(entity)
        return entity, ids

    def clear_objects(self) -> None:
        for e in self._objects:
            self.scene.remove_entity(e)
        self._objects = []

    def look_at(self, eye: FloatArray, target: FloatArray) -> None:
        forward = target - eye
        forward /= np.linalg.norm(forward)
        left = np.cross([0.0, 0.0, 1.0], forward)
        left /= np.linalg.norm(left)
        up = np.cross(forward, left)
        m = np.eye(4)
        m[:3, :3] = np.stack([forward, left, up], axis=1)  # SAPIEN camera: x forward, z up
        m[:3, 3] = eye
        self.camera.set_local_pose(self.sapien.Pose(m))

    def capture(
        self, target_entity: Any | None = None
    ) -> tuple[CameraFrame, npt.NDArray[np.int32]]:
        """Render; return the frame and the per-pixel visual-shape ids."""
        self.scene.update_render()
        self.camera.take_picture()
        rgba = self.camera.get_picture("Color")
        pos = self.camera.get_picture("Position")
        seg = self.camera.get_picture("Segmentation")
        rgb = (np.clip(rgba[..., :3], 0, 1) * 255).astype(np.uint8)
        depth = np.where(pos[..., 3] < 1, -pos[..., 2], 0.0).astype(np.float64)
        model = self.camera.get_model_matrix()  # OpenGL convention camera-to-world
        extr = model @ np.diag([1.0, -1.0, -1.0, 1.0])  # OpenCV convention
        frame = CameraFrame(
            rgb=rgb,
            depth=depth,
            segmentation=seg[..., 1].astype(np.int32),
            intrinsics=np.asarray(self.camera.get_intrinsic_matrix(), dtype=np.float64),
            extrinsics=np.asarray(extr, dtype=np.float64),
            target_id=int(target_entity.per_scene_id) if target_entity is not None else 0,
        )
        return frame, seg[..., 0].astype(np.int32)

    # -- one labelled view -----------------------------------------------------------------
    def render(
        self,
        object_name: str,
        instance_seed: int,
        rng: np.random.Generator,
        *,
        location: str | None = None,
        n_distractors: int = 0,
        distractor_pool: Sequence[str] = (),
        distance: tuple[float, float] = (0.45, 0.7),
        elevation_deg: tuple[float, float] = (35.0, 60.0),
        material: str | None = None,
        texture: str | None = None,
    ) -> LabelledFrame:
        model = self.model(object_name, instance_seed, material, texture)
        loc = location or str(rng.choice(model.cls.locations))
        if loc != self._location:
            self.set_location(loc, rng)
        self._set_lights(rng)
        self.clear_objects()
        yaw = rng.uniform(-np.pi, np.pi)
        pose = _pose(rng.uniform(-0.04, 0.04), rng.uniform(-0.04, 0.04), yaw)
        entity, ids = self.add_model(model, pose)
        names = [n for n in distractor_pool if n != object_name]
        for k in range(n_distractors if names else 0):
            # distractors come from a fixed pool of instances (seeds 50_000+) so they cache
            other = self.model(str(rng.choice(names)), 50_000 + int(rng.integers(3)))
            ang = rng.uniform(0, 2 * np.pi)
            r = rng.uniform(0.16, 0.3)
            self.add_model(
                other, _pose(r * np.cos(ang), r * np.sin(ang), rng.uniform(-np.pi, np.pi))
            )
            del k
        dist = rng.uniform(*distance)
        elev = np.deg2rad(rng.uniform(*elevation_deg))
        az = np.pi + rng.uniform(-0.6, 0.6)  # the robot stands at -x looking towards +x
        target = pose[:3, 3] + np.array([0, 0, 0.4 * model.extents()[2]]) + rng.normal(0, 0.01, 3)
        eye = target + dist * np.array(
            [np.cos(az) * np.cos(elev), np.sin(az) * np.cos(elev), np.sin(elev)]
        )
        self.look_at(eye, target)
        frame, visual = self.capture(entity)
        region_mask = np.zeros(visual.shape, np.int8)
        for vid, region in ids.items():
            region_mask[visual == vid] = region
        cls = model.cls
        values = {
            "shape": cls.shape,
            "material": model.material,
            "texture": model.texture,
            "category": cls.category,
            "location": loc,
        }
        return LabelledFrame(
            frame, values, object_name, region_mask, pose, {"instance_seed": instance_seed}
        )


def _pose(x: float, y: float, yaw: float) -> FloatArray:
    m = np.eye(4)
    c, s = np.cos(yaw), np.sin(yaw)
    m[:2, :2] = [[c, -s], [s, c]]
    m[:3, 3] = [x, y, 0.0]
    return m
