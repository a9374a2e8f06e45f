"""Algorithm 1: imageToLabels → regionsFromCloud → semanticRelation → selectGrasp →
extractGraspPose → sendToRobot, on one environment.

The stages are built once from a run config (:func:`build_stages`), the knowledge base is fitted
once (:func:`fit_kb`), and :func:`run_algorithm1` runs them on an environment, stopping at the
first stage that returns a :class:`NoResult` and recording it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
from omegaconf import DictConfig, OmegaConf

from graspaff.config import TriesConfig
from graspaff.data import resolve_worlds
from graspaff.hookspecs import (
    Environment,
    ExtractGraspPose,
    ImageToLabels,
    RegionsFromCloud,
    SelectGrasp,
    SemanticRelation,
    SendToRobot,
)
from graspaff.registry import ConfigError, Registries
from graspaff.types import (
    CameraFrame,
    ExecutionResult,
    GraspAffordance,
    GraspScene,
    Gripper,
    GripperPose,
    Labels,
    NoResult,
    Regions,
    Selection,
)


@dataclass
class Stages:
    """The stage implementations a run uses (the KB is fitted separately)."""

    perception: ImageToLabels
    regions: RegionsFromCloud
    select: SelectGrasp
    grasp_pose: ExtractGraspPose
    send: SendToRobot

    def oracle(self) -> list[str]:
        """The simulator truth the stages read (their ``simulator_truth``), sorted; empty when
        they use only what a real robot's sensors give."""
        used = {
            str(name)
            for stage in (self.perception, self.regions, self.select, self.grasp_pose)
            for name in getattr(stage, "simulator_truth", ())
        }
        return sorted(used)


def _plain(node: Any) -> dict[str, Any]:
    if node is None:
        return {}
    if isinstance(node, DictConfig):
        plain = OmegaConf.to_container(node, resolve=True)
        assert isinstance(plain, dict)
        return {str(k): v for k, v in plain.items()}
    return dict(node)


def send_node(cfg: DictConfig, output_dir: Path, registries: Registries) -> dict[str, Any]:
    """The run's ``send`` node; an implementation with an ``output_dir`` field left null
    writes into the run's folder."""
    node = _plain(cfg.send)
    if not node:
        names = ", ".join(registries["send"].names()) or "none (install a plugin that has one)"
        raise ConfigError(f"no send implementation selected (send=NAME); available: {names}")
    impl = registries["send"].get(str(node["name"]))
    if "output_dir" in {f.name for f in fields(impl.config)} and node.get("output_dir") is None:
        node["output_dir"] = str(output_dir)
    return node


def build_stages(cfg: DictConfig, registries: Registries, output_dir: Path) -> Stages:
    """Every stage of the run, each checked against its config schema before any work."""

    def build(kind: str) -> Any:
        node = cfg[kind]
        if node is None:
            names = ", ".join(registries[kind].names()) or "none (install a plugin that has one)"
            raise ConfigError(
                f"no {kind} implementation selected ({kind}=NAME); available: {names}"
            )
        return registries[kind].build(node)

    return Stages(
        perception=build("perception"),
        regions=build("regions"),
        select=build("select"),
        grasp_pose=build("grasp_pose"),
        send=registries["send"].build(send_node(cfg, output_dir, registries)),
    )


def robot_and_ik(cfg: DictConfig, registries: Registries) -> tuple[Any, Any]:
    """The run's robot description and IK solver (None where the config names none: the
    scene's defaults)."""
    robot = registries["robot"].build(cfg.robot) if cfg.get("robot") is not None else None
    ik = registries["ik"].build(cfg.ik) if cfg.get("ik") is not None else None
    return robot, ik


def build_scene(registries: Registries, node: Any, robot: Any, ik: Any) -> Any:
    """The scene ``node`` names, its static world built with ``robot`` and ``ik``."""
    scene = registries["scene"].build(node)
    scene.build(robot=robot, ik=ik)
    return scene


def fit_kb(cfg: DictConfig, registries: Registries) -> tuple[SemanticRelation, str, int]:
    """The run's reasoner fitted on the run's worlds: the KB, where its worlds came from, and
    how many it learned from."""
    d = cfg.dataset
    worlds, source = resolve_worlds(d.name, d.path, n_worlds=d.n_worlds, seed=d.seed, noise=d.noise)
    kb: SemanticRelation = registries["reasoner"].build(cfg.reasoner)
    kb.fit(worlds, list(cfg.features.attributes), np.random.default_rng(int(cfg.seed)))
    return kb, source, len(worlds)


@dataclass
class Outcome:
    """What one run of Algorithm 1 produced, stage by stage (None past a failed stage)."""

    frame: CameraFrame | None = None
    labels: Labels | None = None
    regions: Regions | None = None
    ga_r: GraspAffordance | None = None
    selection: Selection | None = None  # the last try's (affordance, region)
    chosen: Selection | None = None  # selectGrasp's first answer, before any next region
    pose: GripperPose | None = None
    result: ExecutionResult | None = None
    failure: NoResult | None = None
    timings_s: dict[str, float] = field(default_factory=dict)
    oracle: list[str] = field(default_factory=list)  # the simulator truth the stages read
    tries: list[dict[str, Any]] = field(default_factory=list)  # region, stage, reason per try

    @property
    def success(self) -> bool:
        return self.result is not None and self.result.success

    @property
    def reason(self) -> str:
        if self.failure is not None:
            return self.failure.reason
        return self.result.reason if self.result is not None else "not_run"

    def as_dict(self, attributes: Sequence[str] = ()) -> dict[str, Any]:
        """The run's record (``run.json``)."""
        labels: dict[str, Any] = {}
        if self.labels is not None:
            for attribute, scores in self.labels.scores.items():
                if attributes and attribute not in attributes:
                    continue
                ranked = sorted(scores.items(), key=lambda kv: -kv[1])
                labels[attribute] = {"value": ranked[0][0], "scores": dict(ranked)}
        result: dict[str, Any]
        if self.result is not None:
            result = self.result.as_dict()
        else:
            result = {"success": False, "reason": self.reason}
        if self.failure is not None:
            result.update(stage=self.failure.stage, detail=self.failure.detail)
        return {
            "oracle": list(self.oracle),
            "labels": labels,
            "regions": list(self.regions.labels) if self.regions is not None else [],
            "ga_r": [[a, r, p] for a, r, p in self.ga_r.ranked()] if self.ga_r is not None else [],
            "selected": (
                {
                    "affordance": self.selection.affordance,
                    "region": self.selection.region,
                    "probability": self.selection.probability,
                    "requested": self.selection.requested,
                }
                if self.selection is not None
                else None
            ),
            "pose": self.pose.as_dict() if self.pose is not None else None,
            "result": result,
            "chosen_region": self.chosen.region if self.chosen is not None else None,
            "tries": list(self.tries),
            "timings_s": dict(self.timings_s),
        }


#: calls whose exceptions propagate (the world itself failed: the caller records that)
UNGUARDED = ("observe", "sendToRobot")

#: execution failures after which no other grasp is tried
FINAL_REASONS = ("unstable", "invalid_pose")


def ranked_poses(value: GripperPose | Sequence[GripperPose]) -> list[GripperPose]:
    """``extractGraspPose``'s answer as a list, best first."""
    return [value] if isinstance(value, GripperPose) else list(value)


def same_grasp(a: GripperPose, b: GripperPose) -> bool:
    """Whether two poses are one grasp: closing axes and approaches within 20°, tool points
    within 2 cm (a parallel gripper's closing axis has no sign)."""
    cos20 = float(np.cos(np.deg2rad(20.0)))
    closing = abs(float(a.rotation[:, 1] @ b.rotation[:, 1])) > cos20
    approach = float(a.approach @ b.approach) > cos20
    near = float(np.linalg.norm(a.position - b.position)) < 0.02
    return bool(closing and approach and near)


def run_algorithm1(
    env: Environment,
    stages: Stages,
    kb: SemanticRelation,
    affordance: str | None = None,
    on_stage: Callable[[str], None] | None = None,
    tries: TriesConfig | None = None,
    strict: bool = False,
) -> Outcome:
    """Algorithm 1 on ``env``; ``on_stage(name)`` is called as each stage starts.

    The pose stage's best pose for the selected region is sent first; a pose the robot refuses
    without moving (``extra["moved"]`` False) hands over to the next one at once.  When an
    executed try fails (other than for a reason in :data:`FINAL_REASONS`) the robot has backed
    off; the scene is observed again, the region re-found and the best pose not tried yet is
    sent, up to ``tries.per_region`` executed tries on a region and ``tries.max`` in all.  When
    the region has no pose left (or none at all) and ``tries.next_region`` is set, the detected
    task's next region is tried, as ``selectGrasp`` ranks the regions left.
    ``Outcome.selection`` and ``Outcome.result`` are the last try's; every try is listed in
    ``Outcome.tries``.

    An exception a perception, reasoning or pose stage raises becomes that stage's
    ``NoResult("internal error")``, so an experiment records it and goes on; with ``strict``
    (tests) it propagates, as do the environment's and ``sendToRobot``'s always."""
    tries = tries or TriesConfig()
    out = Outcome(oracle=stages.oracle())

    def timed(name: str, call: Callable[..., Any], *args: Any) -> Any:
        if on_stage is not None:
            on_stage(name)
        t0 = time.perf_counter()
        try:
            value = call(*args)
        except Exception as exc:  # a stage's bug is its run's failure, unless strict
            if strict or name in UNGUARDED:
                raise
            value = NoResult(name, "internal error", f"{type(exc).__name__}: {exc}")
        out.timings_s[name] = out.timings_s.get(name, 0.0) + time.perf_counter() - t0
        if isinstance(value, NoResult):
            out.failure = value
        return value

    out.frame = timed("observe", env.observe)
    frame = out.frame
    assert frame is not None
    labels = timed("imageToLabels", stages.perception, frame)
    if out.failure is not None:
        return out
    out.labels = labels
    regions = timed("regionsFromCloud", stages.regions, frame)
    if out.failure is not None:
        return out
    out.regions = regions
    out.ga_r = timed("semanticRelation", kb.predict, labels)
    assert out.ga_r is not None
    ga_r = out.ga_r
    selection = timed("selectGrasp", stages.select, ga_r, regions.labels, affordance)
    if out.failure is not None:
        return out
    out.selection = out.chosen = selection
    grasping = _Grasping(out, env, stages, tries, timed, frame, regions, env.gripper())
    left = [r for r in regions.labels if r != selection.region]
    while not grasping.on_region(selection):
        if grasping.executed >= tries.max or not tries.next_region or not left:
            break
        chosen = stages.select(ga_r, left, selection.affordance)
        if isinstance(chosen, NoResult):
            break
        selection = replace(chosen, requested=selection.requested)
        left.remove(selection.region)
    return out


@dataclass
class _Grasping:
    """The grasp tries of one run of :func:`run_algorithm1`, across the regions it tries:
    the poses sent so far, the executed tries, and the latest look at the scene."""

    out: Outcome
    env: Environment
    stages: Stages
    tries: TriesConfig
    timed: Callable[..., Any]  # run_algorithm1's stage call: timed, NoResult recorded
    seen: CameraFrame
    found: Regions
    gripper: Gripper
    sent: list[GripperPose] = field(default_factory=list)
    executed: int = 0

    def on_region(self, selection: Selection) -> bool:
        """Try ``selection``'s region, up to ``tries.per_region`` executed tries; whether the
        run is over (held, a final failure, or the scene not found again after a try)."""
        on_region = 0
        while self.executed < self.tries.max and on_region < self.tries.per_region:
            poses = self.fresh_poses(selection.region)
            if poses is None:
                return False
            sent = self.send(selection, poses)
            if sent != "moved":
                return sent == "over"
            self.executed += 1
            on_region += 1
            if self.executed < self.tries.max and not self.look_again():
                return True
        return False

    def fresh_poses(self, region: int) -> list[GripperPose] | None:
        """The pose stage's ranked poses for ``region`` in the latest look, less those already
        sent; None (recorded as a try) where the region or its poses are not found."""
        patch = self.found.regions.get(region)
        if patch is None:  # looking again, the regions stage no longer finds it
            self.out.failure = NoResult("regionsFromCloud", "region lost", f"region {region}")
            self.out.tries.append(
                {"region": region, "stage": "regionsFromCloud", "reason": "region lost"}
            )
            return None
        scene = GraspScene(self.found, self.gripper)
        value = self.timed("extractGraspPose", self.stages.grasp_pose, patch, self.seen, scene)
        if isinstance(value, NoResult):
            self.out.tries.append({"region": region, "stage": value.stage, "reason": value.reason})
            return None
        poses = ranked_poses(value)
        fresh = [p for p in poses if not any(same_grasp(p, t) for t in self.sent)]
        return [p if p.region is not None else replace(p, region=region) for p in fresh]

    def send(
        self, selection: Selection, poses: Sequence[GripperPose]
    ) -> Literal["over", "moved", "refused"]:
        """Send ``poses`` in turn until one moves the robot: "over" (held, or a final failure),
        "moved" (an executed try failed) or "refused" (each was refused without moving)."""
        out = self.out
        for pose in poses:
            out.selection, out.pose, out.failure = selection, pose, None
            self.sent.append(pose)
            result = self.timed("sendToRobot", self.stages.send, pose, self.env)
            out.result = result
            out.tries.append(
                {"region": selection.region, "stage": "sendToRobot", "reason": result.reason}
            )
            if result.success or result.reason in FINAL_REASONS:
                return "over"
            if result.extra.get("moved", True) is not False:
                return "moved"
        return "refused"

    def look_again(self) -> bool:
        """Observe the scene and find its regions again (the object may have moved); whether
        the regions stage found them."""
        self.seen = self.timed("observe", self.env.observe)
        again = self.timed("regionsFromCloud", self.stages.regions, self.seen)
        if isinstance(again, NoResult):
            return False
        self.found, self.out.failure = again, None
        return True
