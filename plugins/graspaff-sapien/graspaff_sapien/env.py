"""The SAPIEN world of a scene and the per-episode :class:`SapienEnvironment`."""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from graspaff.grasping import SurfaceContext
from graspaff.types import CameraFrame, FloatArray, Gripper, ObjectMesh, Truth
from graspaff_sapien.objects import ObjectModel, RenderStyle
from graspaff_sapien.robots import RobotSpec, load_sapien_robot, rest_qpos, set_drive_targets

if TYPE_CHECKING:
    from graspaff_sapien.scenes import Scene

#: OpenGL camera (x right, y up, z back) -> OpenCV camera (x right, y down, z forward).
GL_TO_CV = np.diag([1.0, -1.0, -1.0, 1.0])
#: Subtracted from SAPIEN's intrinsic matrix: its principal point is half a pixel further
#: from the image origin than OpenCV's for the same camera.
OPENGL_TO_CV_PIXELS = np.array([[0.0, 0.0, 0.5], [0.0, 0.0, 0.5], [0.0, 0.0, 0.0]])


def rendering_available() -> bool:
    """Whether SAPIEN can create a Vulkan render device here (lavapipe on CPU machines)."""
    if os.environ.get("GRASPAFF_NO_RENDER"):
        return False
    return _process_render_system() is not None


@functools.cache
def _process_render_system() -> Any:
    """A render system held for the rest of the process, or None where none can be made.

    SAPIEN frees its Vulkan device with the last render system, and lavapipe its compiled
    shaders with it: without this one, every world built after the previous one was dropped
    (each robot-trials class unit, each test) would compile them again (about 5 s idle).
    """
    try:
        import sapien

        return sapien.render.RenderSystem()
    except Exception:
        return None


def _pose(T: FloatArray) -> Any:
    import sapien

    return sapien.Pose(np.asarray(T, dtype=np.float32))


def yaw_matrix(x: float, y: float, z: float, yaw: float) -> FloatArray:
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    T[:3, 3] = (x, y, z)
    return T


def render_material(style: RenderStyle, rng: np.random.Generator | None = None) -> Any:
    import sapien

    mat = sapien.render.RenderMaterial(
        base_color=[*style.color, style.alpha],
        roughness=style.roughness,
        metallic=style.metallic,
        specular=style.specular,
        transmission=style.transmission,
    )
    if (style.noise > 0 or style.speckle > 0) and rng is not None:
        tex = np.ones((64, 64, 3)) * np.asarray(style.color)
        if style.noise > 0:
            tex = tex * (1 + rng.normal(0, style.noise, (64, 64, 1)))
        if style.speckle > 0:
            mask = rng.random((64, 64)) < style.speckle
            tex[mask] = tex[mask] * rng.choice([0.45, 1.5], size=(int(mask.sum()), 1))
        img = np.clip(tex * 255, 0, 255).astype(np.uint8)
        img = np.concatenate([img, np.full((64, 64, 1), 255, np.uint8)], axis=2)
        mat.base_color = [1.0, 1.0, 1.0, style.alpha]
        mat.base_color_texture = sapien.render.RenderTexture2D(
            img, "R8G8B8A8Unorm", filter_mode="nearest"
        )
    return mat


def mesh_render_shape(mesh: Any, material: Any) -> Any:
    import sapien

    tri = np.asarray(mesh.vertices, np.float32)[np.asarray(mesh.faces)]  # flat shading
    v = tri.reshape(-1, 3)
    n = np.repeat(np.asarray(mesh.face_normals, np.float32), 3, axis=0)
    f = np.arange(len(v), dtype=np.uint32).reshape(-1, 3)
    uv = (v[:, :2] * 12.0 + v[:, 2:3] * 7.0).astype(np.float32)  # planar texture coordinates
    return sapien.render.RenderShapeTriangleMesh(v, f, n, uv, material)


@dataclass
class World:
    """What ``Scene.build()`` made: the SAPIEN scene, the robot and the static geometry."""

    scene: Any
    robot: Any
    spec: RobotSpec
    render: bool
    support_top: float
    support_box: tuple[FloatArray, FloatArray]  # (min, max) corners
    head_camera: Any = None
    overview_camera: Any = None
    static_entities: list[Any] = field(default_factory=list)
    episode_entities: list[Any] = field(default_factory=list)
    pad_material: Any = None
    used: bool = False

    @property
    def base_pose(self) -> FloatArray:
        return np.asarray(self.robot.get_root_pose().to_transformation_matrix(), dtype=float)


def _static_box(
    scene: Any,
    size: Any,
    center: Any,
    color: Any,
    render: bool,
    roughness: float = 0.8,
    name: str = "furniture",
) -> Any:
    import sapien

    b = scene.create_actor_builder()
    half = [s / 2 for s in size]
    b.add_box_collision(half_size=half)
    if render:
        b.add_box_visual(
            half_size=half,
            material=sapien.render.RenderMaterial(base_color=[*color, 1.0], roughness=roughness),
        )
    b.set_initial_pose(sapien.Pose(list(center)))
    return b.build_static(name=name)


def build_world(scene_def: Scene, spec: RobotSpec) -> World:
    import sapien

    cfg = scene_def.config
    style = scene_def.style
    render_system = rendering_available()
    render = bool(cfg.render) and render_system
    sapien.physx.set_body_config(
        solver_position_iterations=cfg.solver_iterations, solver_velocity_iterations=2
    )
    sapien.physx.set_shape_config(contact_offset=0.004, rest_offset=0.0)
    sapien.physx.set_scene_config(enable_enhanced_determinism=True, cpu_workers=0)
    sapien.physx.set_default_material(0.8, 0.8, 0.0)
    systems: list[Any] = [sapien.physx.PhysxCpuSystem()]
    if render_system:
        systems.append(sapien.render.RenderSystem())
        scene = sapien.Scene(systems)
    else:
        scene = _PhysicsOnlyScene(systems)
    scene.set_timestep(cfg.timestep)
    statics = []
    floor_mat = (
        sapien.render.RenderMaterial(base_color=[*style.floor, 1.0], roughness=0.7)
        if render
        else None
    )
    scene.add_ground(0.0, render=render, render_material=floor_mat, render_half_size=[4, 4])
    if render:
        scene.set_ambient_light([0.45, 0.45, 0.45])
        scene.add_directional_light(
            [0.3, 0.4, -1.0],
            [0.8, 0.8, 0.75],
            shadow=True,
            position=[0, 0, 3],
            shadow_scale=4.0,
            shadow_map_size=1024,
        )
        scene.add_point_light([0.8, 0.0, 2.3], [1.0, 1.0, 0.95])
        wall = style.walls
        statics += [
            _static_box(scene, (0.05, 6.0, 2.6), (2.6, 0.0, 1.3), wall, render),
            _static_box(scene, (6.0, 0.05, 2.6), (0.0, 2.4, 1.3), wall, render),
            _static_box(scene, (6.0, 0.05, 2.6), (0.0, -2.4, 1.3), wall, render),
        ]
        for f in style.furniture:
            c = f.center
            if f.on_support:
                c = (c[0], c[1], c[2] + cfg.support_height - 0.72)
            statics.append(_static_box(scene, f.size, c, f.color, render, f.roughness))
    # the support: top slab + legs/cabinet
    h, x0, d, w = cfg.support_height, cfg.support_x, cfg.support_depth, cfg.support_width
    top_th = 0.04
    cy = -0.1
    statics.append(
        _static_box(
            scene,
            (d, w, top_th),
            (x0 + d / 2, cy, h - top_th / 2),
            style.support,
            render,
            0.6,
            name="support",
        )
    )
    if style.support_kind in ("counter", "vanity counter"):
        statics.append(
            _static_box(
                scene,
                (d - 0.1, w, h - top_th),
                (x0 + d / 2 + 0.05, cy, (h - top_th) / 2),
                tuple(0.8 * c for c in style.support),
                render,
            )
        )
    else:
        for sx in (x0 + 0.05, x0 + d - 0.05):
            for sy in (cy - w / 2 + 0.05, cy + w / 2 - 0.05):
                statics.append(
                    _static_box(
                        scene,
                        (0.05, 0.05, h - top_th),
                        (sx, sy, (h - top_th) / 2),
                        tuple(0.7 * c for c in style.support),
                        render,
                    )
                )
    robot = load_sapien_robot(scene, spec, visuals=render_system)
    pad_mat = sapien.physx.PhysxMaterial(1.2, 1.2, 0.0)
    for link in robot.get_links():
        if link.get_name() in spec.gripper.pad_links:
            for shape in link.get_collision_shapes():
                shape.set_physical_material(pad_mat)
    world = World(
        scene=scene,
        robot=robot,
        spec=spec,
        render=render,
        support_top=h,
        support_box=(np.array([x0, cy - w / 2, 0.0]), np.array([x0 + d, cy + w / 2, h])),
        static_entities=statics,
        pad_material=pad_mat,
    )
    if render:
        link = next(lk for lk in robot.get_links() if lk.get_name() == spec.camera_link)
        wh, hh = cfg.head_camera
        world.head_camera = scene.add_mounted_camera(
            "head",
            link.entity,
            _pose(spec.camera_offset),
            int(wh),
            int(hh),
            np.deg2rad(50),
            0.05,
            8.0,
        )
        ow, oh = cfg.overview_camera
        cam = scene.add_camera("overview", int(ow), int(oh), np.deg2rad(45), 0.05, 10.0)
        eye = np.array([0.75, -1.35, 1.45])
        look = np.array([0.55, -0.15, h])
        fwd = (look - eye) / np.linalg.norm(look - eye)
        left = np.cross([0, 0, 1.0], fwd)
        left /= np.linalg.norm(left)
        up = np.cross(fwd, left)
        T = np.eye(4)
        T[:3, :3] = np.column_stack([fwd, left, up])
        T[:3, 3] = eye
        cam.entity.set_pose(_pose(T))
        world.overview_camera = cam
    return world


def _physics_only_scene_class() -> type:
    import sapien

    class PhysicsOnlyScene(sapien.Scene):
        """A scene without a render system (SAPIEN's own ``__del__`` needs one)."""

        def __del__(self) -> None:
            pass

    return PhysicsOnlyScene


def _PhysicsOnlyScene(systems: list[Any]) -> Any:
    return _physics_only_scene_class()(systems)


class SapienEnvironment:
    """One episode: the object instance on the support, distractors, the robot at rest."""

    def __init__(
        self,
        scene_def: Scene,
        world: World,
        model: ObjectModel,
        region: int,
        distractors: list[ObjectModel],
        rng: np.random.Generator,
        seed: int,
    ) -> None:
        import sapien

        self.scene_def = scene_def
        self.world = world
        self.model = model
        self.region = region
        self.seed = seed
        self.steps = 0
        for e in world.episode_entities:  # reuse a built world: clear the last episode
            world.scene.remove_entity(e)
        world.episode_entities = []
        robot = world.robot
        q = rest_qpos(robot, world.spec)
        robot.set_qpos(q)
        robot.set_qvel(np.zeros_like(q))
        set_drive_targets(robot, q)
        cfg = scene_def.config
        _lo, _hi = world.support_box
        x = cfg.support_x + float(rng.uniform(*world.spec.object_x_m))
        y = float(rng.uniform(*world.spec.object_y_m))
        nominal, spread = model.cls.yaw  # the catalogue's orientation hint
        yaw = nominal + float(rng.uniform(-spread, spread))
        self.initial_pose = yaw_matrix(x, y, world.support_top + 0.0005, yaw)
        self.target = self._add_object(model, self.initial_pose, rng, name=f"target:{model.name}")
        self.target_id = int(self.target.per_scene_id)
        self.distractor_models = distractors
        self.distractors = []
        for k, dm in enumerate(distractors):
            dx = cfg.support_x + 0.38 + 0.06 * (k % 2)
            dy = 0.12 + 0.2 * k + float(rng.uniform(-0.03, 0.03))
            T = yaw_matrix(dx, dy, world.support_top + 0.0005, float(rng.uniform(-np.pi, np.pi)))
            self.distractors.append(self._add_object(dm, T, rng, name=f"distractor:{dm.name}"))
        # let everything settle on the support
        for _ in range(int(0.3 / world.scene.get_timestep())):
            self.step()
        self.settled_pose = self.object_pose()
        _ = sapien

    # -- building ---------------------------------------------------------------------------
    def _add_object(
        self, model: ObjectModel, T: FloatArray, rng: np.random.Generator, name: str
    ) -> Any:
        import sapien

        world = self.world
        mat = sapien.physx.PhysxMaterial(model.friction, model.friction * 0.9, 0.05)
        parts = model.collision_parts()
        volume = sum(float(p.mesh.volume) for p in parts)
        density = model.mass / max(volume, 1e-9)
        body = sapien.physx.PhysxRigidDynamicComponent()
        for p in parts:
            shape = sapien.physx.PhysxCollisionShapeConvexMesh(
                np.asarray(p.mesh.vertices, np.float32), [1.0, 1.0, 1.0], mat
            )
            shape.set_density(density)
            body.attach(shape)
        entity = sapien.Entity()
        entity.name = name
        entity.add_component(body)
        self.part_render_ids: dict[int, int] = getattr(self, "part_render_ids", {})
        if world.render:
            rb = sapien.render.RenderBodyComponent()
            base = render_material(model.style, rng)
            for p in model.parts:
                shape = mesh_render_shape(p.mesh, base)
                rb.attach(shape)
            entity.add_component(rb)
        entity.set_pose(_pose(T))
        world.scene.add_entity(entity)
        if world.render and name.startswith("target"):
            rb = entity.find_component_by_type(sapien.render.RenderBodyComponent)
            for shape, p in zip(rb.render_shapes, model.parts, strict=True):
                self.part_render_ids[int(shape.per_scene_id)] = p.region
        body.set_linear_damping(0.05)
        body.set_angular_damping(0.1)
        world.episode_entities.append(entity)
        return entity

    # -- state ------------------------------------------------------------------------------
    def object_pose(self) -> FloatArray:
        return np.asarray(self.target.get_pose().to_transformation_matrix(), dtype=float)

    def object_body(self) -> Any:
        import sapien

        return self.target.find_component_by_type(sapien.physx.PhysxRigidDynamicComponent)

    def step(self) -> None:
        robot = self.world.robot
        robot.set_qf(robot.compute_passive_force(gravity=True, coriolis_and_centrifugal=False))
        self.world.scene.step()
        self.steps += 1

    # -- Environment protocol ---------------------------------------------------------------
    def observe(self) -> CameraFrame:
        """The head camera's RGB, depth (m), segmentation (entity ids) and calibration."""
        return self._frame(self.world.head_camera)

    def gripper(self) -> Gripper:
        """The robot's gripper, approached from its shoulder where the base stands now."""
        return self.world.spec.gripper_geometry(np.asarray(self.world.base_pose, dtype=float))

    def overview(self) -> CameraFrame:
        return self._frame(self.world.overview_camera)

    def _frame(self, cam: Any) -> CameraFrame:
        if cam is None:
            raise RuntimeError(
                "rendering is not available (install Mesa lavapipe >= 24.3: "
                "plugins/graspaff-sapien/scripts/install-system-deps.sh) or scene.render=false"
            )
        self.world.scene.update_render()
        cam.take_picture()
        rgba = cam.get_picture("Color")
        rgb = (np.clip(rgba[..., :3], 0, 1) * 255).astype(np.uint8)
        pos = cam.get_picture("Position")
        depth = (-pos[..., 2]).astype(np.float64)
        depth[pos[..., 3] >= 1.0] = 0.0
        seg = cam.get_picture("Segmentation")
        self._last_mesh_seg = seg[..., 0].astype(np.int32)
        K = np.asarray(cam.get_intrinsic_matrix(), dtype=np.float64) - OPENGL_TO_CV_PIXELS
        T = np.asarray(cam.get_model_matrix(), dtype=np.float64) @ GL_TO_CV
        return CameraFrame(
            rgb=rgb,
            depth=depth,
            segmentation=seg[..., 1].astype(np.int32),
            intrinsics=K,
            extrinsics=T,
            target_id=self.target_id,
            truth=Truth(
                object=self.model.cls.name,
                scene=self.scene_def.name,
                values=self.values(),
                region_mask=self.region_map(),
                surface=self.surface_context(),
                support_z=float(self.world.support_top),
            ),
        )

    def region_map(self) -> np.ndarray:
        """Per-pixel region label (0 elsewhere) of the last rendered frame."""
        seg = getattr(self, "_last_mesh_seg", None)
        if seg is None:
            return np.zeros((0, 0), np.int32)
        out = np.zeros_like(seg)
        for rid, region in self.part_render_ids.items():
            out[seg == rid] = region
        return out

    def region_points_world(self, region: int, n: int = 400) -> FloatArray:
        pts = self.model.region_points(region, n, seed=self.seed)
        T = self.object_pose()
        return np.asarray(pts @ T[:3, :3].T + T[:3, 3], dtype=float)

    def surface_context(self, n: int = 3000) -> SurfaceContext:
        """The object's surface samples (world, current pose) with their region labels."""
        import trimesh

        mesh, labels = self.model.mesh()
        pts, faces = trimesh.sample.sample_surface(mesh, n, seed=self.seed)
        T = self.object_pose()
        world = np.asarray(pts, dtype=float) @ T[:3, :3].T + T[:3, 3]
        normals = np.asarray(mesh.face_normals, dtype=float)[faces] @ T[:3, :3].T
        return SurfaceContext(world, np.asarray(labels)[faces], normals)

    def values(self) -> dict[str, str]:
        """The target's attribute values here (its location is the scene's)."""
        cls = self.model.cls
        return {
            "shape": cls.shape,
            "material": self.model.material,
            "texture": self.model.texture,
            "category": cls.category,
            "location": self.scene_def.location,
        }

    def truth(self) -> Truth:
        mesh, labels = self.model.mesh()
        return Truth(
            object=self.model.cls.name,
            scene=self.scene_def.name,
            values=self.values(),
            object_pose=self.object_pose(),
            mesh=ObjectMesh(np.asarray(mesh.vertices), np.asarray(mesh.faces), np.asarray(labels)),
            support_z=float(self.world.support_top),
        )
