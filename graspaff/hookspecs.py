"""graspaff's plugin interface: one registration hook per stage of Algorithm 1, plus tasks,
scenes and robots.

Every hook is called once per run, for every plugin, with a ``register`` callback::

    register(name, factory, config)

``name`` is what a config selects (``+reasoner=mln``), ``factory(config)`` builds the
implementation from an instance of the ``config`` dataclass (the schema a Hydra config node is
checked against, so a typo fails at once).  None of these hooks is ``firstresult``: every
plugin's implementations are collected, and two plugins registering one name is an error.

The built-in implementations are a plugin too (``graspaff.builtin``), loaded through the same
``graspaff`` entry-point group as third-party packages.  The protocols below say what each
stage's implementation must be callable with.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import pluggy

from graspaff.types import (
    CameraFrame,
    ExecutionResult,
    FloatArray,
    GraspAffordance,
    GraspScene,
    Gripper,
    GripperPose,
    Labels,
    NoResult,
    Region,
    Regions,
    Selection,
    Truth,
    World,
)

if TYPE_CHECKING:
    from pathlib import Path

    import numpy as np
    from rich.console import Console

PROJECT = "graspaff"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)

#: ``register(name, factory, config)``: see the module docstring.
Register = Callable[[str, Callable[[Any], Any], type], None]


@runtime_checkable
class ImageToLabels(Protocol):
    """Stage 1: attribute and location scores from the head-camera frame.

    A stage of any kind that reads simulator truth (the segmentation mask, true labels or
    regions: what a real camera does not give) says so in an attribute ``simulator_truth``, a
    tuple of names such as ``("segmentation",)``; runs record them as ``"oracle"``.
    """

    def __call__(self, frame: CameraFrame) -> Labels | NoResult: ...


@runtime_checkable
class RegionsFromCloud(Protocol):
    """Stage 2: the target object's grasp patches, labelled with grasp regions 1-3."""

    def __call__(self, frame: CameraFrame) -> Regions | NoResult: ...


@runtime_checkable
class SemanticRelation(Protocol):
    """Stage 3: a knowledge base fitted on labelled worlds that returns GA_r.

    ``fit`` sees the attributes named in ``attributes`` only (the feature set); ``predict``
    returns P(affordance, region | labels) for the affordances and regions seen in training.
    """

    def fit(
        self, worlds: Sequence[World], attributes: Sequence[str], rng: np.random.Generator
    ) -> None: ...

    def predict(self, labels: Labels) -> GraspAffordance: ...

    def predict_batch(self, labels: Sequence[Labels]) -> list[GraspAffordance]: ...


@runtime_checkable
class SelectGrasp(Protocol):
    """Stage 4: the (affordance, region) to execute, given GA_r and the regions found."""

    def __call__(
        self, ga_r: GraspAffordance, available: Sequence[int], affordance: str | None
    ) -> Selection | NoResult: ...


@runtime_checkable
class ExtractGraspPose(Protocol):
    """Stage 5: gripper poses for the chosen patch, best first.

    Called as ``stage(region, frame, scene)`` with the chosen patch, the frame it was seen in
    and a :class:`~graspaff.types.GraspScene` (every patch found, the gripper).  It returns one
    pose or a ranked list; the pipeline sends the first and, when a try fails, the next (up to
    ``tries.max``; see :func:`graspaff.pipeline.run_algorithm1`)."""

    def __call__(
        self, region: Region, frame: CameraFrame, scene: GraspScene
    ) -> GripperPose | Sequence[GripperPose] | NoResult: ...


@runtime_checkable
class Environment(Protocol):
    """A world the robot acts in (a simulated scene episode, or a real cell)."""

    def observe(self) -> CameraFrame: ...

    def truth(self) -> Truth:
        """What the simulator knows of the episode (the target's class, attribute values, pose,
        labelled mesh, support height)."""
        ...

    def gripper(self) -> Gripper:
        """The gripper of the robot that acts in this world."""
        ...


@runtime_checkable
class SendToRobot(Protocol):
    """Stage 6: execute the grasp in ``env`` and report what happened."""

    def __call__(self, pose: GripperPose, env: Environment) -> ExecutionResult: ...


@runtime_checkable
class CombinesSweep(Protocol):
    """A task that combines the results of a multirun's jobs (``graspaff -m task=NAME ...``):
    :class:`graspaff.sweep.CombineResults` calls ``combine`` once the jobs are done."""

    def combine(self, sweep_dir: Path, console: Console | None) -> dict[str, Any] | None:
        """Read the jobs' results under ``sweep_dir``, write the combined table there (and
        print it to ``console``); None when no job left a result."""
        ...


@runtime_checkable
class Scene(Protocol):
    """A place episodes happen in: the static world is made once, each episode on top of it."""

    def build(self, robot: Any = None, ik: Any = None) -> Any:
        """Make the static world with ``robot`` (a :class:`Robot`) and ``ik`` (an
        :class:`IKSolver`); each has a default."""
        ...

    def initialize(
        self, seed: int, object_name: str | None = None, region: int | None = None
    ) -> Environment:
        """One episode: the object (drawn from ``seed`` when None), its pose, distractors."""
        ...


@runtime_checkable
class Robot(Protocol):
    """A robot description: everything about a robot that the simulator, the motion planner
    and the pose stages use (links, joints, gripper, camera mount, where it grasps from)."""

    name: str

    def gripper_geometry(self, base_pose: FloatArray) -> Gripper:
        """Its gripper as the pose stages see it, for its base at ``base_pose`` (4 x 4)."""
        ...


@runtime_checkable
class IKSolver(Protocol):
    """Inverse (and forward) kinematics of a :class:`Robot`'s arm, in its base frame."""

    def solve(
        self,
        spec: Any,
        target_in_base: FloatArray,
        start: Mapping[str, float] | None = None,
        accept: Callable[[dict[str, float]], bool] | None = None,
    ) -> Any:
        """Joint values reaching ``target_in_base`` (4 x 4) from ``start``, the first solution
        ``accept`` takes; the result says ``ok`` and the errors."""
        ...

    def fk(self, spec: Any, q: Mapping[str, float], frame: str | None = None) -> FloatArray:
        """The pose of ``frame`` (default the tool frame) for joint values ``q``."""
        ...


class GraspaffSpec:
    """The hook specifications.  Each is called as ``hook.NAME(register=callback)``."""

    @hookspec
    def register_image_to_labels(self, register: Register) -> None:
        """Register ``imageToLabels`` implementations (factories return :class:`ImageToLabels`).
        Selected by ``perception=NAME``."""

    @hookspec
    def register_regions_from_cloud(self, register: Register) -> None:
        """Register ``regionsFromCloud`` implementations (:class:`RegionsFromCloud`).
        Selected by ``regions=NAME``."""

    @hookspec
    def register_semantic_relation(self, register: Register) -> None:
        """Register ``semanticRelation`` reasoners (:class:`SemanticRelation`).
        Selected by ``+reasoner=NAME``."""

    @hookspec
    def register_select_grasp(self, register: Register) -> None:
        """Register ``selectGrasp`` strategies (:class:`SelectGrasp`).
        Selected by ``select=NAME``."""

    @hookspec
    def register_extract_grasp_pose(self, register: Register) -> None:
        """Register ``extractGraspPose`` implementations (:class:`ExtractGraspPose`).
        Selected by ``grasp_pose=NAME``."""

    @hookspec
    def register_send_to_robot(self, register: Register) -> None:
        """Register ``sendToRobot`` implementations (:class:`SendToRobot`).
        Selected by ``send=NAME``."""

    @hookspec
    def register_scenes(self, register: Register) -> None:
        """Register scenes; a factory returns a :class:`Scene`.  Selected by ``+scene=NAME``."""

    @hookspec
    def register_robots(self, register: Register) -> None:
        """Register robot descriptions; a factory returns a :class:`Robot`.
        Selected by ``robot=NAME``."""

    @hookspec
    def register_ik_solvers(self, register: Register) -> None:
        """Register inverse-kinematics solvers; a factory returns an :class:`IKSolver`.
        Selected by ``ik=NAME``."""

    @hookspec
    def register_tasks(self, register: Register) -> None:
        """Register tasks; a factory returns a callable ``run(cfg, ctx) -> dict`` where ``cfg``
        is the whole run config and ``ctx`` a :class:`graspaff.registry.RunContext`; one that
        also has a ``combine`` method (:class:`CombinesSweep`) combines a multirun's jobs.
        Selected by ``task=NAME``; its settings are the run's ``task`` node."""


STAGE_HOOKS: Mapping[str, str] = {
    "image_to_labels": "perception",
    "regions_from_cloud": "regions",
    "semantic_relation": "reasoner",
    "select_grasp": "select",
    "extract_grasp_pose": "grasp_pose",
    "send_to_robot": "send",
    "scenes": "scene",
    "robots": "robot",
    "ik_solvers": "ik",
    "tasks": "task",
}
"""Each ``register_*`` hook's suffix and the config key that selects among what it registers."""


__all__ = [
    "PROJECT",
    "STAGE_HOOKS",
    "Environment",
    "ExtractGraspPose",
    "GraspaffSpec",
    "IKSolver",
    "ImageToLabels",
    "NoResult",
    "RegionsFromCloud",
    "Register",
    "Robot",
    "Scene",
    "SelectGrasp",
    "SemanticRelation",
    "SendToRobot",
    "hookimpl",
    "hookspec",
]
