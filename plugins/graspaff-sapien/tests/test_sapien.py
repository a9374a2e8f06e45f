"""graspaff-sapien: URDF preparation, FK/IK, grasps in simulation, the episode task, bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from omegaconf import OmegaConf

from graspaff.figures import project

pytest.importorskip("sapien")
pytest.importorskip("placo")

import graspaff_sapien.plugin as sapien_plugin
from graspaff_sapien.ik import PlacoIK, PlacoIKConfig
from graspaff_sapien.objects import build_object
from graspaff_sapien.robots import (
    active_joint_names,
    load_placo_robot,
    load_sapien_robot,
    panda_spec,
    pr2_spec,
    prepare_urdf,
)
from graspaff_sapien.scenes import Scene, make_scene_config
from graspaff_sapien.send import SapienSend, SapienSendConfig
from graspaff_sapien.trials import grasp_region, robot_xy

from graspaff.grasping import GraspPoseParams, grasp_pose_from_points
from graspaff.plugins import get_plugin_manager, load_registries
from graspaff.registry import ConfigError, RunContext, UnknownImplementation
from graspaff.types import GripperPose

pytestmark = pytest.mark.sim


@pytest.fixture(scope="module")
def registries():
    return load_registries(get_plugin_manager([sapien_plugin], entry_points=False))


@pytest.fixture(scope="module")
def kitchen():
    scene = Scene("kitchen", make_scene_config("kitchen")(render=False, distractors=1))
    scene.build()
    return scene


def _grasp(scene, obj: str, region: int, seed: int = 0, **send_kw):
    env = scene.initialize(seed, obj, region)
    pose = grasp_pose_from_points(
        env.region_points_world(region),
        env.world.support_top,
        robot_xy(env),
        context=env.surface_context(),
        region=region,
    )
    assert isinstance(pose, GripperPose), pose
    return env, pose, SapienSend(SapienSendConfig(**send_kw))(pose, env)


def test_registrations(registries):
    assert registries["scene"].names() == sorted(
        ["office", "kitchen", "dining_room", "bedroom", "bathroom", "living_room", "closet"]
    )
    assert registries["robot"].names() == ["panda", "pr2"]
    assert registries["ik"].names() == ["placo"]
    assert registries["send"].names() == ["dry_run", "sapien"]
    assert "grasp_episode" in registries["task"]


@pytest.mark.parametrize("spec_fn", [pr2_spec, panda_spec])
def test_urdf_preparation_and_load(spec_fn):
    import sapien

    spec = spec_fn()
    path = prepare_urdf(spec)
    text = path.read_text()
    assert "<transmission" not in text and "<gazebo" not in text
    assert "package://" not in text and "<mimic" not in text
    scene = sapien.Scene()
    robot = load_sapien_robot(scene, spec)
    names = active_joint_names(robot)
    assert set(spec.arm_joints) <= set(names)
    assert spec.gripper.driver in names
    for link in robot.get_links():  # self-collision disabled by collision groups
        for shape in link.get_collision_shapes():
            assert shape.get_collision_groups()[3] == 7


@pytest.mark.parametrize("spec_fn", [pr2_spec, panda_spec])
def test_fk_agreement_placo_sapien(spec_fn):
    import sapien

    spec = spec_fn()
    scene = sapien.Scene()  # keep the scene alive while its robot is used
    robot = load_sapien_robot(scene, spec)
    placo_robot = load_placo_robot(spec)
    base_inv = np.linalg.inv(robot.get_root_pose().to_transformation_matrix())
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(10):
        q = []
        for joint in robot.get_active_joints():
            lo, hi = joint.get_limits()[0]
            q.append(rng.uniform(max(lo, -3.0), min(hi, 3.0)))
        robot.set_qpos(np.array(q, dtype=np.float32))
        for name, value in zip(active_joint_names(robot), q, strict=True):
            placo_robot.set_joint(name, float(value))
        placo_robot.update_kinematics()
        for link in robot.get_links():
            try:
                T_p = placo_robot.get_T_world_frame(link.get_name())
            except Exception:
                continue
            T_s = base_inv @ link.get_entity_pose().to_transformation_matrix()
            worst = max(worst, float(np.linalg.norm(T_s[:3, 3] - T_p[:3, 3])))
    assert worst < 1e-3


def test_ik_reachable_and_unreachable():
    spec = pr2_spec()
    ik = PlacoIK(PlacoIKConfig())
    T = np.eye(4)
    T[:3, :3] = np.column_stack([[0, 0, -1.0], [0, 1.0, 0], [1.0, 0, 0]])
    T[:3, 3] = [0.6, -0.2, 0.85]
    res = ik.solve(spec, T)
    assert res.ok and res.position_error_m < 0.004
    reached = ik.fk(spec, res.q)
    assert np.linalg.norm(reached[:3, 3] - T[:3, 3]) < 0.004
    far = T.copy()
    far[:3, 3] = [2.0, -0.2, 0.85]
    bad = ik.solve(spec, far)
    assert not bad.ok and bad.reason == "unreachable" and bad.q == {}
    nan = T.copy()
    nan[0, 3] = math.nan
    assert ik.solve(spec, nan).reason == "invalid_pose"


def test_objects_have_regions_and_mass():
    from graspaff.catalogue import load_catalogue

    for name in load_catalogue():
        model = build_object(name, 0)
        _, labels = model.mesh()
        assert set(labels.tolist()) == {1, 2, 3}, name
        assert 0.01 <= model.mass <= 0.6
    with pytest.raises(UnknownImplementation, match="available"):
        build_object("unicorn", 0)


def test_region_labels_are_observable_from_shape():
    """Regions must be tellable from the geometry: no object is symmetric end to end across
    regions, and a bump takes the region of the surface it sits on."""
    for seed in range(3):
        sponge = {p.region: p.mesh.bounds for p in build_object("sponge", seed).parts}
        assert sponge[1][1][2] < 0.9 * sponge[3][1][2]  # the scrub pad is the thinner end
        mouse = build_object("mouse", seed)
        top = max((p for p in mouse.parts if not p.visual_only), key=lambda p: p.mesh.bounds[1][2])
        assert top.region == 2  # the hump is the shell, at the back
        for name in ("phone", "remote", "stapler"):  # the raised end is region 1 (top edge,
            # emitter, head)
            parts = [p for p in build_object(name, seed).parts if not p.visual_only]
            assert max(parts, key=lambda p: p.mesh.bounds[1][2]).region == 1
    split = 0  # pieces of bumps on a seam
    for seed in range(4):  # the ball's bands are cut at 0.6 r and 1.4 r: bumps too
        ball = build_object("ball", seed, texture="bumpy")
        r = ball.params["diameter"] / 2
        for bump in (p for p in ball.parts if p.visual_only):
            rel = np.asarray(bump.mesh.triangles_center) - [0, 0, r]
            z = r + rel[:, 2] * r / np.linalg.norm(rel, axis=1)  # beneath, on the sphere
            clear = np.min(np.abs(z[:, None] - [0.6 * r, 1.4 * r]), axis=1) > 5e-4
            band = np.where(z < 0.6 * r, 3, np.where(z < 1.4 * r, 2, 1))
            assert np.all(band[clear] == bump.region)
            split += len(bump.mesh.faces) < 80  # a whole bump has 80 faces
    assert split > 0


@pytest.mark.slow
def test_top_grasp_lifts(kitchen):
    _, pose, result = _grasp(kitchen, "knife", 3)
    assert pose.approach[2] < -0.9  # from the top
    assert result.success, result
    assert result.reason == "ok" and result.lift_height_m > 0.07
    assert result.contact_region == 3


@pytest.mark.slow
def test_side_grasp_lifts(kitchen):
    _, pose, result = _grasp(kitchen, "bottle", 2)
    assert abs(pose.approach[2]) < 0.5  # from the side
    assert result.success, result
    assert result.contact_region == 2


@pytest.mark.slow
def test_determinism(kitchen):
    a = _grasp(kitchen, "cup", 1, seed=3)[2]
    b = _grasp(kitchen, "cup", 1, seed=3)[2]
    assert (a.success, a.reason, a.contact_region) == (b.success, b.reason, b.contact_region)
    assert a.lift_height_m == pytest.approx(b.lift_height_m, abs=1e-6)


def test_bad_poses(kitchen):
    env = kitchen.initialize(0, "cup", 2)
    send = SapienSend(SapienSendConfig())
    R = np.column_stack([[0, 0, -1.0], [0, 1.0, 0], [1.0, 0, 0]])
    nan = send(GripperPose(np.array([math.nan, 0.0, 0.8]), R), env)
    assert not nan.success and nan.reason == "invalid_pose"
    far = send(GripperPose(np.array([2.5, 0.0, 0.8]), R), env)
    assert not far.success and far.reason == "unreachable"
    wide = send(GripperPose(np.array([0.6, -0.2, 0.8]), R, width=0.2), env)
    assert not wide.success and wide.reason == "invalid_pose" and wide.extra["too_wide"]
    # a step budget too small to finish: bounded, reported, no hang
    pose = grasp_pose_from_points(
        env.region_points_world(2), env.world.support_top, np.array([0, -0.188])
    )
    short = SapienSend(SapienSendConfig(max_steps=50))(pose, env)
    assert not short.success and short.reason == "unstable" and short.extra["steps"] <= 50


def test_unknown_names(registries, kitchen):
    with pytest.raises(UnknownImplementation, match="kitchen"):
        registries["scene"].get("garage")
    with pytest.raises(UnknownImplementation, match="pr2"):
        registries["robot"].get("atlas")
    with pytest.raises(UnknownImplementation, match="mug"):
        kitchen.initialize(0, "unicorn")


def test_panda_dry_run(tmp_path):
    from graspaff_sapien.send import DryRunConfig, DryRunSend

    scene = Scene("office", make_scene_config("office")(render=False, distractors=0))
    scene.build(robot=panda_spec())
    env = scene.initialize(0, "box", 1)
    pose = grasp_pose_from_points(
        env.region_points_world(1), env.world.support_top, env.world.base_pose[:2, 3]
    )
    result = DryRunSend(DryRunConfig(output_dir=str(tmp_path)))(pose, env)
    assert result.success, result
    doc = json.loads((tmp_path / "dry_run_trajectory.json").read_text())
    assert doc["robot"] == "panda" and len(doc["trajectory"]) > 10


@pytest.mark.slow
def test_grasp_episode_task(registries, tmp_path):
    from graspaff_sapien.env import rendering_available

    cfg = OmegaConf.create(
        {
            "scene": {"name": "dining_room", "distractors": 1},
            "object": "cup",
            "seed": 1,
            "robot": {"name": "pr2"},
            "ik": {"name": "placo"},
            "send": {"name": "sapien"},
        }
    )
    run = registries["task"].build("grasp_episode")
    episode = run(cfg, RunContext(registries, tmp_path))
    saved = json.loads((tmp_path / "episode.json").read_text())
    for key in (
        "object",
        "scene",
        "region",
        "seed",
        "success",
        "reason",
        "lift_height_m",
        "contact_region",
        "timings_s",
    ):
        assert key in saved
    assert saved["region"] == 1 and episode["object"] == "cup"
    assert saved["success"], saved
    if rendering_available():
        assert (tmp_path / "head.png").stat().st_size > 1000
        assert (tmp_path / "overview.png").stat().st_size > 1000


def test_head_camera_points_are_the_rendered_surface_points():
    """Back-projecting a frame's depth with its intrinsics (OpenCV: pixel centres at whole
    coordinates) gives the surface point the renderer saw at each pixel's centre."""
    from graspaff_sapien.env import rendering_available

    if not rendering_available():
        pytest.skip("no Vulkan render device")
    cfg = make_scene_config("office")(distractors=0, head_camera=[160, 120])
    env = Scene("office", cfg).initialize(0, "box")
    frame = env.observe()
    cam = env.world.head_camera
    pos = np.asarray(cam.get_picture("Position"), dtype=np.float64)
    hit = frame.depth > 0
    assert hit.sum() > 1000
    model = np.asarray(cam.get_model_matrix(), dtype=np.float64)
    seen = np.column_stack([pos[hit][:, :3], np.ones(int(hit.sum()))]) @ model.T
    got = frame.point_cloud()
    assert np.abs(got - seen[:, :3]).max() < 1e-4
    # and a world point projects back to its own pixel
    uv = project(frame, got)
    v, u = np.nonzero(hit)
    assert np.abs(uv[:, 0] - u).max() < 1e-3
    assert np.abs(uv[:, 1] - v).max() < 1e-3


def test_scenes_differ_physically():
    heights = {
        name: make_scene_config(name)().support_height
        for name in ("kitchen", "dining_room", "office")
    }
    assert len(set(heights.values())) == 3
    assert heights["kitchen"] > heights["dining_room"] > heights["office"]


def test_flat_object_pose_closes_across_and_clears_support(kitchen):
    """A remote's end is pinched across its width (not along its length into the body), and
    the closed fingertips stay above the support."""
    env = kitchen.initialize(1, "remote", 1)
    pose = grasp_pose_from_points(
        env.region_points_world(1),
        env.world.support_top,
        robot_xy(env),
        context=env.surface_context(),
        region=1,
    )
    assert isinstance(pose, GripperPose)
    long_axis = env.object_pose()[:3, 0]  # the model's long axis is its x
    assert abs(float(pose.rotation[:, 1] @ long_axis)) < 0.3
    p = GraspPoseParams()
    tip_z = pose.position[2] - p.reach(pose.width)  # closed fingertips' lowest point
    assert tip_z - env.world.support_top >= p.finger_clearance_m - 1e-6


@pytest.mark.slow
def test_flat_object_grasp_holds_target_region(kitchen):
    env = kitchen.initialize(0, "sponge", 1)
    result, _ = grasp_region(env, 1, SapienSend(SapienSendConfig()))
    assert result.success, result
    assert result.contact_region == 1 and len(result.extra["attempts"]) >= 1


@pytest.mark.slow
def test_panda_grasp_lifts():
    """The robot is a config: the Panda (example-robot-data) grasps and lifts a cup by its
    rim in simulation."""
    scene = Scene("office", make_scene_config("office")(render=False, distractors=0))
    scene.build(robot=panda_spec())
    env = scene.initialize(0, "cup", 1)
    result, _ = grasp_region(env, 1, SapienSend(SapienSendConfig()))
    assert result.success, result
    assert result.contact_region == 1 and result.lift_height_m > 0.07


def test_a_plugin_adds_a_scene_and_a_grasp_episode_runs_in_it():
    from graspaff_sapien.scenes import SceneSpec, SceneStyle, make_scene_config, scene_factory

    from graspaff.hookspecs import hookimpl

    workshop = SceneSpec(
        "workshop",
        "office",
        (0.78, 0.42, 0.6, 1.2),
        SceneStyle(
            floor=(0.4, 0.4, 0.4),
            walls=(0.8, 0.8, 0.75),
            support=(0.5, 0.35, 0.2),
            support_kind="workbench",
            furniture=(),
        ),
    )

    class WorkshopPlugin:
        @hookimpl
        def register_scenes(self, register):
            register(workshop.name, scene_factory(workshop), make_scene_config(workshop))

    pm = get_plugin_manager([sapien_plugin, WorkshopPlugin()], entry_points=False)
    registries = load_registries(pm)
    assert "workshop" in registries["scene"].names()
    scene = registries["scene"].build({"name": "workshop", "render": False, "distractors": 0})
    assert scene.location == "office" and scene.config.support_height == 0.78
    env = scene.initialize(0, "knife")
    assert env.world.support_top == pytest.approx(0.78)
    result, _pose = grasp_region(env, 3, SapienSend(SapienSendConfig()))
    assert result.success and result.contact_region == 3, result


def test_a_grasp_episode_region_outside_1_to_3_is_refused(registries):
    with pytest.raises(ConfigError, match=r"task.region=99: expected one of \[1, 2, 3\] or null"):
        registries["task"].build({"name": "grasp_episode", "region": 99})


def test_a_scene_names_a_dataset_location():
    from graspaff_sapien.scenes import SceneSpec, builtin_scenes

    style = builtin_scenes()[0].style
    with pytest.raises(ValueError, match="location 'garage'"):
        SceneSpec("garage", "garage", (0.7, 0.4, 0.6, 1.2), style)


def test_the_sapien_scene_robot_and_ik_meet_the_core_protocols(registries):
    from graspaff_sapien.ik import PlacoIK, PlacoIKConfig

    from graspaff.hookspecs import IKSolver, Robot
    from graspaff.hookspecs import Scene as SceneProtocol

    assert isinstance(registries["scene"].build({"name": "office", "render": False}), SceneProtocol)
    assert isinstance(pr2_spec(), Robot) and isinstance(panda_spec(), Robot)
    assert isinstance(PlacoIK(PlacoIKConfig()), IKSolver)
