"""Which trials a robot experiment runs: class × index → scene and seed, and the shards.

Every robot-test class gets ``per_class`` trials.  Trial ``k`` of a class is set in the
``k mod len(S)``-th of the scenes ``S`` the class is found in among the requested ones
(kitchen, dining room, office by default); a class found in none of them (the remote, the ball)
is set in its own locations' scenes, so that the catalogue names what it affords there.  The
seed — which draws the object instance (size, material, texture), its pose and the distractors —
is ``100000 * run_seed + 1000 * class_index + k`` with ``class_index`` the class's position among
the catalogue's robot-test classes: explicit, and the same whatever subset is run.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from graspaff.catalogue import SCENE_LOCATIONS, SCENE_OF_LOCATION, Catalogue, ObjectClass
from graspaff.metrics import SHAPE_CONTEXT
from graspaff.registry import ConfigError


@dataclass(frozen=True)
class TrialSpec:
    """One trial: the class, its index among the class's trials, the scene and the seed."""

    object_class: str
    index: int
    scene: str
    seed: int

    @property
    def id(self) -> str:
        return f"{self.object_class}-{self.scene}-{self.index:03d}"


def scenes_for(cls: ObjectClass, scenes: Sequence[str]) -> list[str]:
    """The requested ``scenes`` where ``cls`` is found, else the scenes of its own locations."""
    found = [s for s in scenes if SCENE_LOCATIONS[s] in cls.locations]
    return found or [SCENE_OF_LOCATION[loc] for loc in cls.locations]


def plan_trials(
    catalogue: Catalogue,
    per_class: int,
    *,
    classes: Sequence[str] = (),
    scenes: Sequence[str] = ("kitchen", "dining_room", "office"),
    seed: int = 0,
) -> list[TrialSpec]:
    """Every trial of the experiment, class by class (catalogue order)."""
    for s in scenes:
        if s not in SCENE_LOCATIONS:
            raise ConfigError(f"task.scenes: unknown scene {s!r}; expected {list(SCENE_LOCATIONS)}")
    robot = catalogue.robot_test_classes()
    names = [c.name for c in robot]
    for name in classes:
        if name not in names:
            raise ConfigError(f"task.classes: {name!r} is not a robot-test class; expected {names}")
    if per_class < 1:
        raise ConfigError(f"task.per_class must be at least 1, got {per_class}")
    specs = []
    for ci, cls in enumerate(robot):
        if classes and cls.name not in classes:
            continue
        where = scenes_for(cls, scenes)
        for k in range(per_class):
            specs.append(
                TrialSpec(cls.name, k, where[k % len(where)], 100_000 * seed + 1000 * ci + k)
            )
    return specs


def shard(specs: Sequence[TrialSpec], index: int, count: int) -> list[TrialSpec]:
    """Shard ``index`` of ``count``: every ``count``-th trial, so each shard sees every class."""
    if count < 1 or not 0 <= index < count:
        raise ConfigError(f"task.shard must be in [0, task.num_shards); got {index} of {count}")
    return [s for i, s in enumerate(specs) if i % count == index]


def shape_context(shape: str) -> str:
    """The paper's shape context of a catalogue shape (:data:`graspaff.metrics.SHAPE_CONTEXT`)."""
    return SHAPE_CONTEXT.get(shape, "irregular")
