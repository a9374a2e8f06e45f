"""The run config's schema, and the Hydra config groups derived from the registries.

Every registered implementation becomes a Hydra config-group entry ``<kind>/<name>`` whose
content is its config dataclass's defaults plus ``name``; so ``+reasoner=l1_logistic`` or
``robot=panda`` work for third-party plugins as for built-ins, with no YAML to write.  The YAML
under ``conf/`` holds the primary config, the feature sets and experiment presets.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf, open_dict

from graspaff.registry import ConfigError, Registries


@dataclass
class DatasetConfig:
    """Where the knowledge-base worlds come from.

    ``path``: a folder in the authors' layout (``data.txt`` of pracmln worlds), or a single
    ``.db`` file.  Without it, ``name`` decides: ``auto`` takes an imported ``ardon2019`` when
    ``graspaff-data import`` stored one and otherwise the embedded catalogue's generated worlds.
    """

    name: str = "auto"  # auto | embedded | an imported dataset's name
    path: str | None = None
    n_worlds: int = 1000  # embedded: how many worlds to generate
    seed: int = 0  # embedded: generator seed
    noise: float = 0.1  # embedded: share of annotator slips


@dataclass
class FeaturesConfig:
    """Which attributes a reasoner may use (paper Table I's feature sets)."""

    name: str = "all_location"
    attributes: list[str] = field(
        default_factory=lambda: ["shape", "material", "texture", "category", "location"]
    )


@dataclass
class TriesConfig:
    """How Algorithm 1 recovers from a failed grasp: at most ``max`` grasps are executed, at
    most ``per_region`` on one region, over the chosen region's ranked poses (re-observed after
    each failed try) and then, with ``next_region``, the detected task's next regions in the
    KB's order.  A pose the robot refuses without moving (unreachable) is not counted."""

    max: int = 4
    per_region: int = 2
    next_region: bool = True


@dataclass
class GraspaffConfig:
    """The root of every run's config.  A key not listed here is a typo and fails at once.

    The settings of the chosen task are its own node, ``task`` (``task.per_class=3`` for
    ``task=robot_trials``), and those of each stage its group's node (``send.lift_height_m``);
    their schemas are the implementations' config dataclasses."""

    task: Any = MISSING
    # Not in the defaults list, so that `+reasoner=NAME` and `+scene=NAME` work (Hydra 1.3);
    # a run without them uses default_reasoner and default_scene.
    reasoner: Any = None
    scene: Any = None
    default_reasoner: str = "mln"
    default_scene: str = "office"
    features: FeaturesConfig = field(default_factory=FeaturesConfig)
    dataset: DatasetConfig = field(default_factory=DatasetConfig)
    seed: int = 0
    seeds: list[int] = field(default_factory=lambda: [0, 1, 2, 3, 4])
    affordance: str | None = None  # the task's requested affordance (None: most probable)
    object: str | None = None  # catalogue class for simulated episodes (None: sampled)
    perception: Any = None
    regions: Any = None
    select: Any = None
    grasp_pose: Any = None
    robot: Any = None
    ik: Any = None
    send: Any = None
    tries: TriesConfig = field(default_factory=TriesConfig)


def tries_config(cfg: DictConfig) -> TriesConfig:
    """The run's ``tries`` node as a :class:`TriesConfig`."""
    t = cfg.tries
    return TriesConfig(int(t.max), int(t.per_region), bool(t.next_region))


def store_configs(registries: Registries, cs: ConfigStore | None = None) -> None:
    """Put the schema and one config-group entry per registered implementation in Hydra's
    ConfigStore."""
    cs = cs if cs is not None else ConfigStore.instance()
    cs.store(name="graspaff_schema", node=GraspaffConfig)
    for kind, registry in registries.kinds.items():
        for impl in registry:
            defaults = dataclasses.asdict(impl.configure())
            cs.store(group=kind, name=impl.name, node={"name": impl.name, **defaults})


def _fail(field_name: str, value: Any, expected: str) -> None:
    raise ConfigError(f"{field_name}={value!r}: expected {expected}")


def check_values(cfg: DictConfig) -> None:
    """Refuse root settings outside their valid ranges, naming the field and the range."""
    from graspaff.catalogue import AFFORDANCES, load_catalogue
    from graspaff.types import ATTRIBUTES

    d = cfg.dataset
    noise = float(d.noise)
    if not 0.0 <= noise <= 1.0:  # also refuses nan
        _fail("dataset.noise", d.noise, "a share from 0 to 1")
    if int(d.n_worlds) < 1:
        _fail("dataset.n_worlds", d.n_worlds, "a whole number of at least 1")
    if int(d.seed) < 0:
        _fail("dataset.seed", d.seed, "a seed of 0 or more")
    if int(cfg.seed) < 0:
        _fail("seed", cfg.seed, "a seed of 0 or more")
    if any(int(s) < 0 for s in cfg.seeds):
        _fail("seeds", list(cfg.seeds), "seeds of 0 or more")
    if int(cfg.tries.max) < 1:
        _fail("tries.max", cfg.tries.max, "a whole number of at least 1")
    if int(cfg.tries.per_region) < 1:
        _fail("tries.per_region", cfg.tries.per_region, "a whole number of at least 1")
    if cfg.affordance is not None and cfg.affordance not in AFFORDANCES:
        _fail("affordance", cfg.affordance, f"one of {list(AFFORDANCES)} or null")
    attributes = list(cfg.features.attributes)
    if not attributes or len(set(attributes)) != len(attributes):
        _fail("features.attributes", attributes, f"distinct attributes among {list(ATTRIBUTES)}")
    if unknown := [a for a in attributes if a not in ATTRIBUTES]:
        _fail(
            "features.attributes",
            attributes,
            f"attributes among {list(ATTRIBUTES)}; unknown: {unknown}",
        )
    if cfg.object is not None:
        load_catalogue()[str(cfg.object)]  # an unknown class lists the available ones


def with_defaults(cfg: DictConfig) -> DictConfig:
    """Fill ``reasoner`` and ``scene`` from their stated defaults when a run names none."""
    with open_dict(cfg):
        if cfg.reasoner is None:
            cfg.reasoner = OmegaConf.create({"name": cfg.default_reasoner})
        if cfg.scene is None:
            cfg.scene = OmegaConf.create({"name": cfg.default_scene})
    return cfg
