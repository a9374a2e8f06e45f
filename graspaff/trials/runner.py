"""Running a robot experiment's trials: one *unit* is one object class's trials, run by one
process that fits the class's held-out knowledge bases once, builds its scenes once, and runs
Algorithm 1 per trial, writing each trial's record as soon as it is done.

Knowledge bases.  On the embedded catalogue, a class's KB is fitted on ``dataset.n_worlds``
worlds generated (seed ``dataset.seed``) from every *other* catalogue class, so it has never
seen the class it is tested on.  The authors' dataset (``dataset.path`` or an imported one) has
no class identity; the KB is then fitted on all of it and the run says so.

Detection.  The trial's affordance is judged against the catalogue's shares at the trial's
location: ``detection`` when it is the expected task (the largest share), ``acceptable`` when
its share is at least 0.2, ``pair`` when it is expected and the region ``selectGrasp`` chose
for it first (``chosen_region``) is the catalogue's region for it.

Success.  A trial's grasp succeeds when the last try (``tries``: the pipeline may try further
poses and the task's next regions, see :func:`graspaff.pipeline.run_algorithm1`) lifted and
held the object (``ExecutionResult.success``, judged by the simulator with its own region check
turned off), the pads held the region that try was for (``contact_region``) and that region's
d_h < 0.2, against the region as the camera saw it (:class:`RegionScorer`).
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml
from omegaconf import DictConfig, OmegaConf

from graspaff.catalogue import load_catalogue
from graspaff.config import tries_config
from graspaff.data import resolve_worlds
from graspaff.data import uses_embedded as data_uses_embedded
from graspaff.figures import scene_figure
from graspaff.hookspecs import Environment, SemanticRelation
from graspaff.metrics import MISSING, bbox_diagonal, mesh_region_points, normalised_hausdorff
from graspaff.pipeline import (
    Outcome,
    Stages,
    build_scene,
    build_stages,
    robot_and_ik,
    run_algorithm1,
)
from graspaff.registry import ConfigError, Registries
from graspaff.trials.plan import TrialSpec, shape_context
from graspaff.trials.store import RECORD_VERSION, TrialStore
from graspaff.types import ATTRIBUTES, CameraFrame, GraspAffordance, Labels, Regions

if TYPE_CHECKING:
    from graspaff.tasks.robot_trials import RobotTrialsConfig

#: d_h below which the chosen region counts as the region the gripper closed on.
DH_SUCCESS = 0.2


def uses_embedded(cfg: DictConfig) -> bool:
    """Whether the run learns from the embedded catalogue (so a class can be held out)."""
    return data_uses_embedded(cfg.dataset.name, cfg.dataset.path)


def features_of(name: str) -> list[str]:
    """The attributes of feature set ``name`` (``conf/features/NAME.yaml``), or an explicit
    ``attr+attr`` list."""
    from graspaff.cli import config_dir

    path = config_dir() / "features" / f"{name}.yaml"
    if path.exists():
        data = yaml.safe_load(path.read_text())
        return [str(a) for a in data["attributes"]]
    if "+" in name or name in ATTRIBUTES:
        return name.split("+")
    raise ConfigError(f"task.compare: unknown feature set {name!r} (conf/features/{name}.yaml)")


def parse_compare(spec: str, default_features: Sequence[str]) -> tuple[str, list[str]]:
    """``REASONER[:FEATURES]`` → (reasoner name, attributes)."""
    name, _, feats = spec.partition(":")
    return name, features_of(feats) if feats else list(default_features)


def fit_held_out(
    cfg: DictConfig,
    registries: Registries,
    reasoner: Any,
    attributes: Sequence[str],
    held_out: str,
    protocol: str = "zero_shot",
) -> tuple[SemanticRelation, dict[str, Any]]:
    """``reasoner`` fitted without ``held_out`` (embedded data, ``protocol`` ``zero_shot``), on
    every class (``seen``, generator seed ``dataset.seed + 1``), or on the authors' data."""
    d = cfg.dataset
    embedded = uses_embedded(cfg)
    seen = protocol == "seen"
    others = [c for c in load_catalogue() if c != held_out] if embedded and not seen else None
    seed = int(d.seed) + 1 if embedded and seen else int(d.seed)
    worlds, source = resolve_worlds(
        d.name, d.path, n_worlds=d.n_worlds, seed=seed, noise=d.noise, classes=others
    )
    if not embedded:
        note = "authors' data: no class identity, so no class is held out"
        info: dict[str, Any] = {"source": f"{source} ({note})", "held_out": None}
    elif seen:
        info = {"source": f"{source}, every class (seen)", "held_out": None}
    else:
        info = {"source": f"{source}, without {held_out}", "held_out": held_out}
    kb: SemanticRelation = registries["reasoner"].build(reasoner)
    kb.fit(worlds, list(attributes), np.random.default_rng(int(cfg.seed)))
    info["n_worlds"] = len(worlds)
    return kb, info


@dataclass
class TrialTruth:
    """What a trial is judged against, taken when the object was observed."""

    values: dict[str, str]
    location: str
    affordances: list[str]  # every affordance people name for the class here
    expected: list[str]  # the expected task(s): the largest share here
    acceptable: list[str]  # a share of at least ACCEPTABLE_SHARE here
    region_of: dict[str, int]  # the catalogue's region for each of the class's affordances
    vertices: np.ndarray
    faces: np.ndarray
    face_regions: np.ndarray
    pose: np.ndarray
    size: float


def judge_truth(env: Environment, object_class: str) -> TrialTruth:
    """The trial's truth from ``env.truth()``, which must give the target's values, mesh and
    pose."""
    t = env.truth()
    if t.values is None or t.mesh is None or t.object_pose is None:
        raise ValueError("the environment's truth() gives no values, mesh and object_pose")
    cls = load_catalogue()[object_class]
    location = str(t.values["location"])
    vertices = np.asarray(t.mesh.vertices, dtype=float)
    return TrialTruth(
        values={a: str(t.values[a]) for a in ATTRIBUTES},
        location=location,
        affordances=[a.name for a in cls.affordances_at(location)],
        expected=list(cls.expected_at(location)),
        acceptable=list(cls.acceptable_at(location)),
        region_of={a.name: a.region for a in cls.affordances},
        vertices=vertices,
        faces=np.asarray(t.mesh.faces),
        face_regions=np.asarray(t.mesh.face_regions),
        pose=np.asarray(t.object_pose, dtype=float),
        size=bbox_diagonal(vertices),
    )


class RegionScorer:
    """d_h of each predicted region against the true region as the camera saw it (cached).

    The truth is the observed frame's rendered region map (``frame.truth.region_mask``,
    the truth ``task=eval_perception`` scores against): the back-projected pixels of the
    region.  It models self-occlusion, so the inside of a mug that the camera cannot see is
    not counted as region points.  A frame without a region map (a fake environment) falls
    back to the mesh's camera-facing faces (:func:`graspaff.metrics.mesh_region_points`)."""

    def __init__(
        self,
        regions: Regions | None,
        truth: TrialTruth,
        camera: np.ndarray,
        seed: int,
        frame: CameraFrame | None = None,
    ):
        self.regions, self.truth, self.camera, self.seed = regions, truth, camera, seed
        self.region_map = _region_map(frame)
        self.frame = frame
        self.cache: dict[int, float] = {}

    def truth_points(self, region: int) -> np.ndarray:
        if self.region_map is not None and self.frame is not None:
            return self.frame.point_cloud(self.region_map == region)
        t = self.truth
        return mesh_region_points(
            t.vertices,
            t.faces,
            t.face_regions,
            region,
            t.pose,
            rng=np.random.default_rng([self.seed, region]),
            view_from=self.camera,
        )

    def __call__(self, region: int | None) -> float:
        if region is None or self.regions is None or region not in self.regions.regions:
            return MISSING
        if region not in self.cache:
            pred = np.asarray(self.regions.regions[region].points, dtype=float)
            gt = self.truth_points(region)
            self.cache[region] = normalised_hausdorff(pred, gt, self.truth.size)
        return self.cache[region]


def _region_map(frame: CameraFrame | None) -> np.ndarray | None:
    """The frame's rendered region map when it has one of the depth's shape."""
    truth = frame.truth if frame is not None else None
    mask = truth.region_mask if truth is not None else None
    if mask is None or frame is None or np.shape(mask) != np.shape(frame.depth):
        return None
    return np.asarray(mask)


def predicted_affordance(outcome_sel: Any, ga_r: GraspAffordance | None) -> str | None:
    if outcome_sel is not None:
        return str(outcome_sel.affordance)
    if ga_r is not None and len(ga_r.affordances):
        return str(ga_r.affordances[int(np.argmax(ga_r.p_affordance))])
    return None


def _result_dict(outcome: Outcome) -> dict[str, Any] | None:
    if outcome.result is None:
        return None
    r = outcome.result
    extra = {k: v for k, v in r.extra.items() if k in ("detail", "dry_run", "max_lift_m", "steps")}
    return {
        "success": bool(r.success),
        "reason": r.reason,
        "lift_height_m": float(r.lift_height_m),
        "contact_region": r.contact_region,
        "n_contacts": len(r.contact_points),
        **extra,
    }


def judge_task(truth: TrialTruth, affordance: str | None, region: int | None) -> dict[str, bool]:
    """``detection``: the affordance is the expected task at the trial's location;
    ``acceptable``: people name it there with a share of at least 0.2; ``pair``: it is expected
    and the region is the catalogue's for it."""
    detection = affordance is not None and affordance in truth.expected
    return {
        "detection": detection,
        "acceptable": affordance is not None and affordance in truth.acceptable,
        "pair": detection and region is not None and truth.region_of.get(str(affordance)) == region,
    }


def judge(
    spec: TrialSpec,
    outcome: Outcome,
    truth: TrialTruth,
    score: RegionScorer,
    compare: Mapping[str, SemanticRelation],
    stages: Stages,
    affordance: str | None,
) -> dict[str, Any]:
    """The trial's record fields that judge ``outcome`` (see the module docstring)."""
    sel = outcome.selection
    aff = predicted_affordance(sel, outcome.ga_r)
    chosen = outcome.chosen
    task = judge_task(truth, aff, chosen.region if chosen is not None else None)
    d_h = score(sel.region if sel is not None else None)
    grasp: bool | None
    failure: dict[str, Any] | None = None
    if outcome.failure is not None:
        f = outcome.failure
        failure = {"stage": f.stage, "reason": f.reason, "detail": f.detail}
    result = outcome.result
    if result is None:
        grasp = False
    elif result.extra.get("dry_run"):
        grasp = None  # planned only: nothing was lifted
    else:
        held = result.success and sel is not None and result.contact_region == sel.region
        grasp = bool(held and d_h < DH_SUCCESS)
        if not grasp:
            if not result.success:
                reason, detail = result.reason, str(result.extra.get("detail", ""))
            elif not held:
                reason = "wrong_region"
                detail = f"held region {result.contact_region}, chose {sel.region if sel else None}"
            else:
                reason, detail = "region_off", f"d_h {d_h:.3f} >= {DH_SUCCESS}"
            failure = {"stage": "sendToRobot", "reason": reason, "detail": detail}
    cmp: dict[str, Any] = {}
    labels: Labels | None = outcome.labels
    for name, kb in compare.items():
        if labels is None:
            cmp[name] = {"affordance": None, "region": None, "detection": False, "d_h": MISSING}
            continue
        ga = kb.predict(labels)
        picked = (
            stages.select(ga, outcome.regions.labels, affordance)
            if outcome.regions is not None
            else None
        )
        sel2 = picked if picked is not None and not hasattr(picked, "stage") else None
        a2 = predicted_affordance(sel2, ga)
        r2 = sel2.region if sel2 is not None else None
        cmp[name] = {
            "affordance": a2,
            "region": r2,
            **judge_task(truth, a2, r2),
            "d_h": score(r2),
        }
    return {
        "truth_affordances": truth.affordances,
        "expected_tasks": truth.expected,
        "predicted_affordance": aff,
        **task,
        "d_h": float(d_h),
        "region_d_h": {str(k): v for k, v in sorted(score.cache.items())},
        "grasp": grasp,
        "failure": failure,
        "compare": cmp,
    }


def run_trial(
    spec: TrialSpec,
    scene: Any,
    stages: Stages,
    kb: SemanticRelation,
    compare: Mapping[str, SemanticRelation],
    cfg: DictConfig,
    figure_dir: Path | None,
    top: int = 3,
) -> dict[str, Any]:
    """One trial's record; an exception anywhere is recorded as the trial's failure."""
    t0 = time.perf_counter()
    cls = load_catalogue()[spec.object_class]
    record: dict[str, Any] = {
        "id": spec.id,
        "class": spec.object_class,
        "shape": cls.shape,
        "shape_context": shape_context(cls.shape),
        "scene": spec.scene,
        "index": spec.index,
        "seed": spec.seed,
        "version": RECORD_VERSION,
    }
    try:
        env = scene.initialize(spec.seed, spec.object_class)
        truth = judge_truth(env, spec.object_class)
        t_scene = time.perf_counter() - t0
        outcome = run_algorithm1(env, stages, kb, cfg.affordance, tries=tries_config(cfg))
        camera = outcome.frame.extrinsics[:3, 3] if outcome.frame is not None else None
        score = RegionScorer(
            outcome.regions, truth, np.asarray(camera), spec.seed, frame=outcome.frame
        )
        judged = judge(spec, outcome, truth, score, compare, stages, cfg.affordance)
        plain = outcome.as_dict()
        record.update(
            oracle=plain["oracle"],
            location=truth.location,
            instance={k: truth.values[k] for k in ("material", "texture")},
            labels={a: e["value"] for a, e in plain["labels"].items()},
            label_scores={a: e["scores"][e["value"]] for a, e in plain["labels"].items()},
            regions=plain["regions"],
            ga_r=plain["ga_r"],
            selected=plain["selected"],
            chosen_region=plain["chosen_region"],
            tries=plain["tries"],
            pose=plain["pose"],
            result=_result_dict(outcome),
            **judged,
        )
        if figure_dir is not None and outcome.frame is not None:
            failure = judged["failure"]
            scene_figure(
                outcome.frame,
                figure_dir / f"{spec.id}.png",
                outcome.regions,
                outcome.ga_r,
                outcome.selection,
                top=top,
                title=f"{spec.object_class} in the {spec.scene} (trial {spec.id})",
                outcome=(
                    f"held region {outcome.selection.region}"
                    if judged["grasp"] and outcome.selection is not None
                    else f"failed: {failure['stage']} {failure['reason']}"
                    if failure
                    else "not executed"
                ),
                pose=outcome.pose,
            )
        timings = {"scene": t_scene, **outcome.timings_s}
    except Exception as exc:  # a crash in one trial is that trial's failure
        record.update(
            detection=False,
            acceptable=False,
            pair=False,
            d_h=MISSING,
            grasp=False,
            selected=None,
            failure={
                "stage": "exception",
                "reason": type(exc).__name__,
                "detail": f"{exc}\n{traceback.format_exc(limit=4)}",
            },
            compare={},
        )
        timings = {}
    timings["total"] = time.perf_counter() - t0
    record["timings_s"] = timings
    return record


@dataclass
class Unit:
    """The trials of one class that one process runs (plain data: it crosses processes)."""

    cfg: dict[str, Any]
    settings: RobotTrialsConfig
    object_class: str
    specs: list[TrialSpec]
    trials_dir: str
    output_dir: str
    fingerprint: str


def run_unit(
    unit: Unit,
    registries: Registries | None = None,
    on_trial: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Run ``unit``'s trials, writing each record into ``unit.trials_dir`` when done."""
    if registries is None:
        from graspaff.plugins import load_registries

        registries = load_registries()
    cfg = OmegaConf.create(unit.cfg)
    assert isinstance(cfg, DictConfig)
    t0 = time.perf_counter()
    stages = build_stages(cfg, registries, Path(unit.output_dir))  # poses carry their region
    settings = unit.settings
    kb, info = fit_held_out(
        cfg, registries, cfg.reasoner, cfg.features.attributes, unit.object_class, settings.protocol
    )
    compare = {}
    for kb_spec in settings.compare:
        name, attributes = parse_compare(kb_spec, list(cfg.features.attributes))
        compare[kb_spec], _ = fit_held_out(
            cfg, registries, {"name": name}, attributes, unit.object_class, settings.protocol
        )
    fit_s = time.perf_counter() - t0
    store = TrialStore(Path(unit.trials_dir), unit.fingerprint)
    figure_dir = Path(unit.trials_dir) if settings.figures else None
    robot, ik = robot_and_ik(cfg, registries)
    scenes: dict[str, Any] = {}
    records: list[dict[str, Any]] = []
    for spec in unit.specs:
        if spec.scene not in scenes:
            t1 = time.perf_counter()
            scenes[spec.scene] = build_scene(registries, {"name": spec.scene}, robot, ik)
            fit_s += time.perf_counter() - t1
        record = run_trial(
            spec, scenes[spec.scene], stages, kb, compare, cfg, figure_dir, settings.top
        )
        record["kb"] = {
            "reasoner": str(cfg.reasoner.name),
            "features": list(cfg.features.attributes),
            **info,
        }
        record["unit_setup_s"] = fit_s if not records else 0.0
        record["fingerprint"] = unit.fingerprint
        store.write(record)
        records.append(record)
        if on_trial is not None:
            on_trial(record)
    return records
