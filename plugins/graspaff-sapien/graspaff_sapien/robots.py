"""Robot descriptions (``robot=pr2``, ``robot=panda``) and URDF preparation for SAPIEN.

Both robots come from the official descriptions shipped in the PyPI package
``example-robot-data`` (BSD).  placo loads the URDF as shipped (``ROS_PACKAGE_PATH`` set to the
package's share folder); SAPIEN 3.0.3's URDF loader needs it prepared (:func:`prepare_urdf`):

* ``<transmission>`` and ``<gazebo>`` elements are dropped (the loader does not know them);
* ``package://`` mesh paths are resolved to absolute paths;
* ``<mimic>`` tags are removed, and links that only served the PR2 gripper's closed-chain
  linkage (``*_parallel_*``) with them: the loader turns mimic joints into stiff tendons and
  skips one fingertip.  The simulated gripper instead drives one finger joint with a
  force-limited PD drive and makes the others follow its measured angle (see
  :class:`GripperSpec`), which closes the PR2's pads parallel;
* self-collision between the robot's links is disabled after loading (their convex hulls overlap
  at rest) by collision groups, see :func:`load_sapien_robot`.

The prepared file is written atomically into a cache folder (``~/.cache/graspaff/urdf`` or
``$GRASPAFF_CACHE``), keyed by a hash of the source and of the preparation code's version.
"""

from __future__ import annotations

import hashlib
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from graspaff.data import write_atomic
from graspaff.types import FloatArray, Gripper

PREP_VERSION = "3"


def robots_share() -> Path:
    """``<site-packages>/cmeel.prefix/share``, where example-robot-data installs its files."""
    import sys

    for entry in map(Path, sys.path):
        candidate = entry / "cmeel.prefix" / "share"
        if (candidate / "example-robot-data" / "robots").is_dir():
            return candidate
    raise FileNotFoundError("example-robot-data's cmeel.prefix/share folder not found on sys.path")


def cache_dir() -> Path:
    root = Path(os.environ.get("GRASPAFF_CACHE", Path.home() / ".cache" / "graspaff"))
    path = root / "urdf"
    path.mkdir(parents=True, exist_ok=True)
    return path


@dataclass(frozen=True)
class GripperSpec:
    """A gripper driven through one joint (``driver``), the others following its angle.

    ``followers`` maps a joint to the multiplier of the driver's measured position it tracks.
    ``open`` / ``closed`` are the driver's targets; ``max_opening_m`` the widest object the pads
    can straddle; ``force_limit`` the driver's effort limit (N or N m), which sets grip force.
    """

    driver: str
    followers: Mapping[str, float]
    open: float
    closed: float
    max_opening_m: float
    force_limit: float
    stiffness: float
    damping: float
    pad_links: tuple[str, ...]
    # How far the closed fingertips reach past the tool point along the approach, as
    # tip_reach_m - tip_reach_k * width^2 (the PR2's fingers swing forward as they close).
    tip_reach_m: float
    tip_reach_k: float = 0.0
    pad_half_width_m: float = 0.011  # each pad's extent either side of the closing plane
    pad_length_m: float = 0.02  # each pad's extent back from the tool point


@dataclass(frozen=True)
class RobotSpec:
    """Everything the simulator, the IK and the motion planner need to know about a robot."""

    name: str
    urdf: Path  # as shipped (placo loads this one)
    base_link: str
    tool_frame: str  # the frame a GripperPose is reached with (after ``grasp_to_tool``)
    grasp_to_tool: FloatArray  # (3, 3): the tool frame's axes expressed in the grasp frame
    arm_joints: tuple[str, ...]
    extra_ik_joints: tuple[str, ...]  # e.g. the PR2 torso, when ``use_torso``
    rest: Mapping[str, float]  # every joint not listed stays at 0
    ik_seed: Mapping[str, float]  # the "elbow out" seed of the arm
    gripper: GripperSpec
    camera_link: str
    camera_offset: FloatArray  # (4, 4) camera pose in camera_link (SAPIEN x-forward convention)
    base_xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    drop_links: tuple[str, ...] = ()  # links removed in the SAPIEN URDF (with their joints)
    arm_stiffness: float = 4000.0
    arm_damping: float = 200.0
    arm_force_limit: float = 300.0
    link_count_hint: int = 0
    # links kept clear of the support along planned paths: the arm (always) and the hand's
    # tool point and fingertips (outside the final approach)
    arm_check_links: tuple[str, ...] = ()
    tip_check_links: tuple[str, ...] = ()
    elbow_link: str | None = None  # IK solutions with this link near the support are rejected
    # where grasps are approached from, in the base frame (x, y): the arm's shoulder
    shoulder_xy: tuple[float, float] = (0.0, 0.0)
    # where episodes put the object, in the base frame: x beyond the support's near edge, y
    object_x_m: tuple[float, float] = (0.2, 0.27)
    object_y_m: tuple[float, float] = (-0.1, 0.1)
    extra: Mapping[str, Any] = field(default_factory=dict)

    def gripper_geometry(self, base_pose: FloatArray) -> Gripper:
        """The gripper as the grasp-pose stages see it, for the robot's base at ``base_pose``."""
        g = self.gripper
        xy = base_pose[:2, 3] + base_pose[:2, :2] @ np.asarray(self.shoulder_xy, dtype=float)
        return Gripper(
            max_opening_m=g.max_opening_m,
            tip_reach_m=g.tip_reach_m,
            tip_reach_k=g.tip_reach_k,
            pad_half_width_m=g.pad_half_width_m,
            pad_length_m=g.pad_length_m,
            approach_xy=(float(xy[0]), float(xy[1])),
        )


# -- configs (the Hydra schemas of robot=pr2 / robot=panda) --------------------------------------


@dataclass
class PR2Config:
    """``robot=pr2``: the PR2 from example-robot-data, right arm, parallel gripper."""

    torso: float = 0.20  # torso_lift_joint height (m, 0 - 0.31)
    head_tilt: float = 0.85  # rad, positive looks down
    head_pan: float = -0.15
    use_torso: bool = False  # let the IK move the torso too
    grip_force: float = (
        8.0  # finger drive effort limit (N m at the finger joint, ~90 N at the pads)
    )


@dataclass
class PandaConfig:
    """``robot=panda``: the Franka Panda from example-robot-data on a pedestal."""

    pedestal_height: float = 0.55
    grip_force: float = 40.0  # finger drive force limit (N)


def _camera_pose(xyz: tuple[float, float, float], pitch: float = 0.0) -> FloatArray:
    c, s = np.cos(pitch), np.sin(pitch)
    T = np.eye(4)
    T[:3, :3] = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    T[:3, 3] = xyz
    return T


def pr2_spec(cfg: PR2Config | None = None) -> RobotSpec:
    cfg = cfg or PR2Config()
    share = robots_share()
    urdf = share / "example-robot-data/robots/pr2_description/urdf/pr2.urdf"
    arm = (
        "r_shoulder_pan_joint",
        "r_shoulder_lift_joint",
        "r_upper_arm_roll_joint",
        "r_elbow_flex_joint",
        "r_forearm_roll_joint",
        "r_wrist_flex_joint",
        "r_wrist_roll_joint",
    )
    rest = {
        "torso_lift_joint": cfg.torso,
        "head_tilt_joint": cfg.head_tilt,
        "head_pan_joint": cfg.head_pan,
        # left arm parked out to the side, hanging down
        "l_shoulder_pan_joint": 0.7,
        "l_shoulder_lift_joint": 1.25,
        "l_upper_arm_roll_joint": 1.6,
        "l_elbow_flex_joint": -1.9,
        "l_forearm_roll_joint": 0.0,
        "l_wrist_flex_joint": -0.6,
        "l_wrist_roll_joint": 0.0,
        # right arm parked up, elbow out
        "r_shoulder_pan_joint": -1.2,
        "r_shoulder_lift_joint": 0.0,
        "r_upper_arm_roll_joint": -1.6,
        "r_elbow_flex_joint": -1.9,
        "r_forearm_roll_joint": 0.0,
        "r_wrist_flex_joint": -0.6,
        "r_wrist_roll_joint": 0.0,
        "r_gripper_l_finger_joint": 0.5,
        "r_gripper_r_finger_joint": 0.5,
        "r_gripper_l_finger_tip_joint": 0.5,
        "r_gripper_r_finger_tip_joint": 0.5,
    }
    seed = {
        "r_shoulder_pan_joint": -0.4,
        "r_shoulder_lift_joint": 0.3,
        "r_upper_arm_roll_joint": -1.5,
        "r_elbow_flex_joint": -1.5,
        "r_forearm_roll_joint": 1.5,
        "r_wrist_flex_joint": -1.0,
        "r_wrist_roll_joint": 0.0,
    }
    gripper = GripperSpec(
        driver="r_gripper_l_finger_joint",
        followers={
            "r_gripper_r_finger_joint": 1.0,
            "r_gripper_l_finger_tip_joint": 1.0,
            "r_gripper_r_finger_tip_joint": 1.0,
        },
        open=0.54,
        closed=0.0,
        max_opening_m=0.09,
        force_limit=cfg.grip_force,
        stiffness=100.0,
        damping=4.0,
        pad_links=("r_gripper_l_finger_tip_link", "r_gripper_r_finger_tip_link"),
        tip_reach_m=0.0193,  # measured on the prepared URDF's fingertip hulls
        tip_reach_k=1.87,
    )
    return RobotSpec(
        name="pr2",
        urdf=urdf,
        base_link="base_footprint",
        tool_frame="r_gripper_tool_frame",
        grasp_to_tool=np.eye(3),
        arm_joints=arm,
        extra_ik_joints=("torso_lift_joint",) if cfg.use_torso else (),
        rest=rest,
        ik_seed=seed,
        gripper=gripper,
        camera_link="head_plate_frame",
        camera_offset=_camera_pose((0.0, 0.0, 0.05)),
        arm_check_links=(
            "r_elbow_flex_link",
            "r_forearm_link",
            "r_wrist_flex_link",
            "r_gripper_palm_link",
        ),
        tip_check_links=(
            "r_gripper_tool_frame",
            "r_gripper_l_finger_tip_link",
            "r_gripper_r_finger_tip_link",
        ),
        elbow_link="r_elbow_flex_link",
        shoulder_xy=(0.0, -0.188),  # the right arm's shoulder
        object_y_m=(-0.28, -0.12),  # in front of the right arm
        drop_links=(
            "r_gripper_l_parallel_link",
            "r_gripper_r_parallel_link",
            "l_gripper_l_parallel_link",
            "l_gripper_r_parallel_link",
        ),
    )


def panda_spec(cfg: PandaConfig | None = None) -> RobotSpec:
    cfg = cfg or PandaConfig()
    share = robots_share()
    urdf = share / "example-robot-data/robots/panda_description/urdf/panda.urdf"
    arm = tuple(f"panda_joint{i}" for i in range(1, 8))
    rest = {
        "panda_joint1": 0.0,
        "panda_joint2": -0.6,
        "panda_joint3": 0.0,
        "panda_joint4": -2.4,
        "panda_joint5": 0.0,
        "panda_joint6": 1.9,
        "panda_joint7": 0.785,
        "panda_finger_joint1": 0.04,
        "panda_finger_joint2": 0.04,
    }
    seed = {
        "panda_joint1": 0.0,
        "panda_joint2": 0.2,
        "panda_joint3": 0.0,
        "panda_joint4": -2.0,
        "panda_joint5": 0.0,
        "panda_joint6": 2.2,
        "panda_joint7": 0.785,
    }
    gripper = GripperSpec(
        driver="panda_finger_joint1",
        followers={"panda_finger_joint2": 1.0},
        open=0.04,
        closed=0.0,
        max_opening_m=0.08,
        force_limit=cfg.grip_force,
        stiffness=2000.0,
        damping=100.0,
        pad_links=("panda_leftfinger", "panda_rightfinger"),
        tip_reach_m=0.01,  # the finger pads end 9 mm past panda_hand_tcp
    )
    # grasp frame: x approach, y closing.  Panda TCP: z approach, y finger axis.
    grasp_to_tool = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    return RobotSpec(
        name="panda",
        urdf=urdf,
        base_link="panda_link0",
        tool_frame="panda_hand_tcp",
        grasp_to_tool=grasp_to_tool,
        arm_joints=arm,
        extra_ik_joints=(),
        rest=rest,
        ik_seed=seed,
        gripper=gripper,
        camera_link="panda_link0",  # a fixed "head" camera above and behind the base
        camera_offset=_camera_pose((-0.1, 0.0, 0.75), pitch=0.75),
        base_xyz=(0.05, 0.0, cfg.pedestal_height),
        arm_check_links=("panda_link4", "panda_link5", "panda_link6", "panda_hand"),
        tip_check_links=("panda_hand_tcp", "panda_leftfinger", "panda_rightfinger"),
        elbow_link="panda_link4",
        arm_stiffness=2000.0,
        arm_damping=150.0,
        arm_force_limit=200.0,
    )


# -- URDF preparation ------------------------------------------------------------------------


_DROP_ELEMENTS = ("transmission", "gazebo")


def _strip_elements(text: str, tag: str) -> str:
    text = re.sub(rf"<{tag}\b[^>]*/>", "", text)
    return re.sub(rf"<{tag}\b.*?</{tag}>", "", text, flags=re.S)


def prepare_urdf_text(
    text: str, share: Path, drop_links: tuple[str, ...] = (), visuals: bool = True
) -> str:
    """The SAPIEN-ready URDF text (see the module docstring)."""
    import xml.etree.ElementTree as ET

    text = re.sub(r"<!--.*?-->", "", text, flags=re.S)
    for tag in _DROP_ELEMENTS:
        text = _strip_elements(text, tag)
    text = text.replace("package://", f"{share}/")
    root = ET.fromstring(text)
    drop = set(drop_links)
    for link in list(root.findall("link")):
        if link.get("name") in drop:
            root.remove(link)
    for joint in list(root.findall("joint")):
        child = joint.find("child")
        if child is not None and child.get("link") in drop:
            root.remove(joint)
            continue
        for mimic in joint.findall("mimic"):
            joint.remove(mimic)
    if not visuals:  # physics-only (no render system): the loader would add render shapes
        for link in root.findall("link"):
            for vis in link.findall("visual"):
                link.remove(vis)
    for elem in root.iter():  # the loader warns on unknown tags such as <verbose>
        for sub in list(elem):
            if sub.tag in ("verbose", "safety_controller", "calibration"):
                elem.remove(sub)
    missing = [
        m.get("filename", "")
        for m in root.iter("mesh")
        if not Path(m.get("filename", "")).is_file()
    ]
    if missing:
        raise FileNotFoundError(f"URDF meshes not found after resolving package://: {missing[:3]}")
    return ET.tostring(root, encoding="unicode")


def prepare_urdf(spec: RobotSpec, visuals: bool = True) -> Path:
    """Prepared URDF for ``spec`` in the cache (built once, atomically)."""
    source = spec.urdf.read_text()
    share = robots_share()
    key = hashlib.sha256(
        f"{PREP_VERSION}|{share}|{spec.drop_links}|{visuals}|".encode() + source.encode()
    ).hexdigest()[:16]
    path = cache_dir() / f"{spec.name}{'' if visuals else '-collision'}-{key}.urdf"
    if not path.is_file():
        write_atomic(path, prepare_urdf_text(source, share, spec.drop_links, visuals))
    return path


@cache
def _ros_package_path() -> str:
    share = str(robots_share())
    os.environ["ROS_PACKAGE_PATH"] = share + (
        os.pathsep + os.environ["ROS_PACKAGE_PATH"] if os.environ.get("ROS_PACKAGE_PATH") else ""
    )
    return share


def load_placo_robot(spec: RobotSpec) -> Any:
    """The robot as shipped, in placo (pinocchio), collisions ignored."""
    import placo

    _ros_package_path()
    robot = placo.RobotWrapper(str(spec.urdf), placo.Flags.ignore_collisions)
    for name, value in spec.rest.items():
        if name in robot.joint_names():
            robot.set_joint(name, value)
    robot.update_kinematics()
    return robot


ROBOT_COLLISION_GROUP_BIT = 1 << 1


def load_sapien_robot(scene: Any, spec: RobotSpec, visuals: bool = True) -> Any:
    """Load the prepared URDF into ``scene``: fixed base, no self-collision, drives set."""
    import sapien

    loader = scene.create_urdf_loader()
    loader.fix_root_link = True
    robot = loader.load(str(prepare_urdf(spec, visuals)))
    if robot is None:
        raise RuntimeError(f"SAPIEN could not load the prepared URDF of {spec.name}")
    robot.name = spec.name
    robot.set_root_pose(sapien.Pose(list(spec.base_xyz)))
    for link in robot.get_links():
        for shape in link.get_collision_shapes():
            g = shape.get_collision_groups()
            # groups[2] bits shared and groups[3] equal -> the pair is ignored: no self-collision
            shape.set_collision_groups([g[0], g[1], g[2] | ROBOT_COLLISION_GROUP_BIT, 7])
    grip = spec.gripper
    gripper_joints = {grip.driver, *grip.followers}
    arm = set(spec.arm_joints) | set(spec.extra_ik_joints)
    for joint in robot.get_active_joints():
        name = joint.get_name()
        if name in arm or name in gripper_joints:
            # PhysX joint friction scales with the joint's reaction force: on the heavy PR2
            # shoulder it holds the arm several mm off its drive target.  The real arm is
            # backdrivable and its controllers track to well under a millimetre.
            joint.set_friction(0.0)
        if name == grip.driver:
            joint.set_drive_property(grip.stiffness, grip.damping, grip.force_limit)
        elif name in gripper_joints:
            # followers: acceleration-mode drives (normalised by the light links' inertia)
            joint.set_drive_property(1.0e5, 600.0, grip.force_limit * 4, mode="acceleration")
        elif name in arm:
            joint.set_drive_property(spec.arm_stiffness, spec.arm_damping, spec.arm_force_limit)
        else:
            joint.set_drive_property(spec.arm_stiffness * 2, spec.arm_damping * 2, 1e5)
    for link in robot.get_links():
        link.set_disable_gravity(False)
    q = rest_qpos(robot, spec)
    robot.set_qpos(q)
    set_drive_targets(robot, q)
    robot.set_qvel(np.zeros_like(q))
    return robot


def rest_qpos(robot: Any, spec: RobotSpec) -> np.ndarray:
    names = [j.get_name() for j in robot.get_active_joints()]
    return np.array([spec.rest.get(n, 0.0) for n in names], dtype=np.float32)


def active_joint_names(robot: Any) -> list[str]:
    return [j.get_name() for j in robot.get_active_joints()]


def set_drive_targets(robot: Any, q: np.ndarray) -> None:
    for joint, value in zip(robot.get_active_joints(), q, strict=True):
        joint.set_drive_target(float(value))
