"""SAPIEN scenes (``+scene=office`` ...): the dataset's seven locations, and any a plugin adds.

A scene is one :class:`SceneSpec` (name, location, support, style); a plugin adds one with
``register(spec.name, scene_factory(spec), make_scene_config(spec))`` in its
``register_scenes`` hook.

A scene's ``build()`` makes the static world once: floor, walls, the support the object stands
on (table, desk, counter, shelf ...) at a height the PR2 reaches, location-typical furniture and
colours, lights, and the robot.  ``initialize(seed, object_name, region)`` then places one
episode's object (an instance drawn from the seed), its pose on the support, and distractors,
and returns a :class:`SapienEnvironment`.

World frame: the robot base at the origin facing +x; the support's front edge at
``support_x`` in front of it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from graspaff.catalogue import SCENE_LOCATIONS, VOCABULARY, load_catalogue
from graspaff.registry import UnknownImplementation
from graspaff_sapien.objects import build_object

Color = tuple[float, float, float]


@dataclass
class Furniture:
    """A static box: ``size`` full extents, ``center`` its centre (world), ``color``."""

    size: tuple[float, float, float]
    center: tuple[float, float, float]
    color: Color
    roughness: float = 0.8
    on_support: bool = False  # stands on the support: follows the scene's support height


@dataclass(frozen=True)
class SceneStyle:
    floor: Color
    walls: Color
    support: Color
    support_kind: str
    furniture: tuple[Furniture, ...]
    light: Color = (1.0, 1.0, 1.0)


def _f(
    size: Sequence[float],
    center: Sequence[float],
    color: Color,
    roughness: float = 0.8,
    on_support: bool = False,
) -> Furniture:
    """``center`` z of furniture ``on_support`` is given for a 0.72 m support."""
    return Furniture(
        (size[0], size[1], size[2]),
        (center[0], center[1], center[2]),
        color,
        roughness,
        on_support,
    )


#: (support_height, support_x, support_depth, support_width) per scene: a kitchen counter is
#: higher than a dining table, an office desk lower; the furniture differs in depth too.
SUPPORTS: dict[str, tuple[float, float, float, float]] = {
    "kitchen": (0.82, 0.40, 0.62, 1.4),  # worktop, 82 cm
    "dining_room": (0.75, 0.45, 0.9, 1.5),  # dining table, 75 cm
    "office": (0.70, 0.42, 0.7, 1.4),  # desk, 70 cm
    "bedroom": (0.68, 0.43, 0.55, 1.0),  # nightstand desk
    "bathroom": (0.80, 0.40, 0.5, 1.2),  # vanity counter
    "living_room": (0.64, 0.44, 0.55, 1.0),  # side table
    "closet": (0.84, 0.38, 0.5, 1.4),  # shelf
}


WOOD, DARK_WOOD, WHITE, STEEL = (
    (0.6, 0.42, 0.25),
    (0.35, 0.22, 0.12),
    (0.92, 0.92, 0.9),
    (0.7, 0.72, 0.75),
)

STYLES: dict[str, SceneStyle] = {
    "kitchen": SceneStyle(
        floor=(0.75, 0.72, 0.65),
        walls=(0.95, 0.93, 0.85),
        support=(0.85, 0.85, 0.82),
        support_kind="counter",
        furniture=(
            _f((0.6, 0.7, 1.8), (1.25, 1.0, 0.9), WHITE, 0.3),  # fridge
            _f((0.6, 0.6, 0.9), (1.25, -0.9, 0.45), (0.2, 0.2, 0.22), 0.4),  # stove
            _f((0.5, 0.5, 0.02), (1.25, -0.9, 0.91), (0.1, 0.1, 0.1), 0.2),  # hob
            _f((0.35, 1.4, 0.6), (1.8, -0.1, 1.6), (0.55, 0.75, 0.6)),  # wall cabinets
        ),
    ),
    "dining_room": SceneStyle(
        floor=DARK_WOOD,
        walls=(0.85, 0.78, 0.7),
        support=WOOD,
        support_kind="dining table",
        furniture=(
            _f((0.45, 0.45, 0.45), (0.95, 0.75, 0.225), (0.45, 0.25, 0.15)),  # chairs
            _f((0.45, 0.45, 0.45), (0.95, -0.95, 0.225), (0.45, 0.25, 0.15)),
            _f((0.05, 0.45, 0.5), (1.18, 0.75, 0.7), (0.45, 0.25, 0.15)),
            _f((0.4, 1.6, 0.85), (1.9, -0.1, 0.425), (0.4, 0.2, 0.12)),  # sideboard
            _f((0.02, 0.9, 0.6), (2.1, -0.1, 1.5), (0.2, 0.35, 0.6)),  # painting
        ),
    ),
    "office": SceneStyle(
        floor=(0.35, 0.37, 0.42),
        walls=(0.88, 0.9, 0.92),
        support=(0.8, 0.78, 0.72),
        support_kind="desk",
        furniture=(
            _f((0.05, 0.5, 0.32), (1.0, 0.45, 0.98), (0.05, 0.05, 0.06), 0.3, True),  # monitor
            _f((0.15, 0.2, 0.1), (1.0, 0.45, 0.77), (0.1, 0.1, 0.1), on_support=True),
            _f((0.35, 0.9, 1.9), (1.9, -0.9, 0.95), (0.5, 0.5, 0.55)),  # bookshelf
            _f((0.25, 0.05, 0.3), (1.8, -0.9, 1.25), (0.7, 0.15, 0.15)),  # books
            _f((0.25, 0.05, 0.3), (1.8, -0.8, 1.25), (0.15, 0.3, 0.7)),
            _f((0.5, 0.5, 0.5), (1.2, 1.2, 0.25), (0.15, 0.15, 0.18)),  # office chair
        ),
    ),
    "bedroom": SceneStyle(
        floor=(0.7, 0.55, 0.4),
        walls=(0.82, 0.78, 0.9),
        support=(0.95, 0.95, 0.95),
        support_kind="nightstand desk",
        furniture=(
            _f((2.0, 1.5, 0.45), (2.0, 1.4, 0.225), (0.9, 0.9, 0.95)),  # bed
            _f((0.6, 1.5, 0.15), (1.1, 1.4, 0.5), (0.55, 0.35, 0.6)),  # duvet
            _f((0.3, 0.5, 0.12), (2.8, 1.4, 0.5), WHITE),  # pillow
            _f((0.6, 1.2, 2.0), (1.9, -1.3, 1.0), (0.55, 0.4, 0.3)),  # wardrobe
        ),
    ),
    "bathroom": SceneStyle(
        floor=(0.9, 0.92, 0.95),
        walls=(0.6, 0.8, 0.85),
        support=WHITE,
        support_kind="vanity counter",
        furniture=(
            _f((0.02, 0.6, 0.8), (1.3, -0.1, 1.5), (0.8, 0.85, 0.9), 0.05),  # mirror
            _f((0.7, 1.6, 0.55), (1.6, 1.3, 0.275), WHITE, 0.2),  # bathtub
            _f((0.45, 0.4, 0.45), (1.2, -1.2, 0.225), WHITE, 0.2),  # toilet
            _f((0.1, 0.6, 0.02), (1.25, 1.3, 1.2), (0.9, 0.3, 0.3)),  # towel rail
        ),
    ),
    "living_room": SceneStyle(
        floor=(0.55, 0.4, 0.3),
        walls=(0.93, 0.87, 0.75),
        support=(0.3, 0.2, 0.15),
        support_kind="side table",
        furniture=(
            _f((0.9, 2.0, 0.45), (2.2, 0.0, 0.225), (0.25, 0.35, 0.55)),  # sofa
            _f((0.25, 2.0, 0.5), (2.6, 0.0, 0.6), (0.25, 0.35, 0.55)),
            _f((0.1, 1.0, 0.6), (1.5, 1.3, 1.0), (0.02, 0.02, 0.02), 0.1),  # TV
            _f((1.6, 1.2, 0.01), (1.8, 0.0, 0.005), (0.7, 0.2, 0.2)),  # rug
        ),
    ),
    "closet": SceneStyle(
        floor=(0.6, 0.5, 0.4),
        walls=(0.75, 0.7, 0.65),
        support=(0.85, 0.8, 0.7),
        support_kind="shelf",
        furniture=(
            _f((0.5, 1.6, 0.03), (1.05, -0.1, 1.35), (0.85, 0.8, 0.7)),  # upper shelf
            _f((0.05, 0.05, 1.2), (1.2, -0.1, 1.6), STEEL, 0.3),  # rail post
            _f((0.25, 0.3, 0.7), (1.1, -0.7, 1.0), (0.2, 0.3, 0.6)),  # hanging clothes
            _f((0.25, 0.3, 0.75), (1.1, 0.35, 0.95), (0.7, 0.2, 0.3)),
            _f((0.25, 0.3, 0.6), (1.1, 0.75, 1.05), (0.9, 0.85, 0.7)),
            _f((0.4, 0.4, 0.3), (1.3, 0.9, 0.15), (0.3, 0.25, 0.2)),  # shoe box
        ),
    ),
}


@dataclass(frozen=True)
class SceneSpec:
    """A scene as a plugin registers it: its name (``+scene=NAME``), the dataset location it
    stands for (the KB's evidence), its support (height, front edge in front of the robot
    base, depth, width; metres) and its look (floor, walls, furniture, light)."""

    name: str
    location: str
    support: tuple[float, float, float, float]
    style: SceneStyle

    def __post_init__(self) -> None:
        locations = VOCABULARY["location"]
        if self.location not in locations:
            raise ValueError(
                f"scene {self.name!r}: location {self.location!r}; expected one of {locations}"
            )


def builtin_scenes() -> tuple[SceneSpec, ...]:
    """The dataset's seven locations as scenes."""
    return tuple(
        SceneSpec(name, SCENE_LOCATIONS[name], SUPPORTS[name], style)
        for name, style in STYLES.items()
    )


def scene_spec(scene: SceneSpec | str) -> SceneSpec:
    """``scene`` itself, or the built-in scene of that name."""
    if isinstance(scene, SceneSpec):
        return scene
    found = {spec.name: spec for spec in builtin_scenes()}
    if scene not in found:
        raise UnknownImplementation("scene", scene, sorted(found))
    return found[scene]


@dataclass
class SceneConfig:
    """A scene's parameters (the Hydra schema of ``+scene=NAME``)."""

    objects: list[str] = field(default_factory=list)  # catalogue classes that may appear
    support_height: float = 0.72
    support_x: float = 0.42  # support front edge, m in front of the robot base
    support_depth: float = 0.6
    support_width: float = 1.3
    distractors: int = 2
    render: bool = True
    head_camera: list[int] = field(default_factory=lambda: [640, 480])
    overview_camera: list[int] = field(default_factory=lambda: [640, 480])
    timestep: float = 1.0 / 250.0
    solver_iterations: int = 20


def default_objects(scene: SceneSpec | str) -> list[str]:
    """The catalogue classes found at ``scene``'s location."""
    location = scene_spec(scene).location
    return [c.name for c in load_catalogue().values() if location in c.locations]


def make_scene_config(scene: SceneSpec | str) -> type:
    """A config dataclass for ``scene`` whose ``objects`` default to its location's classes
    and whose support (height, position, size) is the scene's own."""
    spec = scene_spec(scene)
    objects = default_objects(spec)
    h, x, depth, width = spec.support

    @dataclass
    class _Config(SceneConfig):
        objects: list[str] = field(default_factory=lambda: list(objects))
        support_height: float = h
        support_x: float = x
        support_depth: float = depth
        support_width: float = width

    _Config.__name__ = _Config.__qualname__ = (
        "".join(p.title() for p in spec.name.split("_")) + "SceneConfig"
    )
    _Config.__doc__ = (
        f"``+scene={spec.name}``: {spec.style.support_kind} in a {spec.name.replace('_', ' ')}."
    )
    return _Config


def scene_factory(spec: SceneSpec) -> Any:
    """The registry factory of ``spec``: its config in, a :class:`Scene` out."""

    def factory(config: SceneConfig) -> Scene:
        return Scene(spec, config)

    return factory


class Scene:
    """One location: ``build()`` the static world once, ``initialize()`` each episode."""

    def __init__(self, spec: SceneSpec | str, config: SceneConfig) -> None:
        spec = scene_spec(spec)
        self.spec = spec
        self.name = spec.name
        self.location = spec.location
        self.config = config
        self.style = spec.style
        self._built: Any = None
        self._robot_spec: Any = None
        self._ik: Any = None

    # -- static world -----------------------------------------------------------------------
    def build(self, robot: Any = None, ik: Any = None) -> Any:
        """Build the static scene with ``robot`` (a RobotSpec; PR2 by default) and an IK."""
        from graspaff_sapien.env import build_world
        from graspaff_sapien.ik import PlacoIK, PlacoIKConfig
        from graspaff_sapien.robots import pr2_spec

        self._robot_spec = robot or pr2_spec()
        self._ik = ik or PlacoIK(PlacoIKConfig())
        self._built = build_world(self, self._robot_spec)
        return self._built

    def initialize(
        self, seed: int, object_name: str | None = None, region: int | None = None
    ) -> Any:
        """An episode: object ``object_name`` (from this scene's list; drawn from ``seed``
        when None), its pose and the distractors sampled from ``seed``."""
        from graspaff_sapien.env import SapienEnvironment

        catalogue = load_catalogue()
        rng = np.random.default_rng([int(seed), 7])
        allowed = list(self.config.objects) or list(catalogue)
        for name in allowed:
            catalogue[name]  # unknown names list the available ones
        if object_name is None:
            object_name = allowed[int(rng.integers(len(allowed)))]
        else:
            catalogue[object_name]
        cls = catalogue[object_name]
        if region is None:
            region = cls.graspable[0] if cls.graspable else 2
        if region not in (1, 2, 3):
            raise ValueError(f"region must be 1, 2 or 3, got {region!r}")
        if self._built is None:
            self.build()
        elif self._built.used:  # a fresh physics world per episode: same seed, same result
            from graspaff_sapien.env import build_world

            self._built = build_world(self, self._robot_spec)
        self._built.used = True
        model = build_object(object_name, int(seed))
        others = [n for n in allowed if n != object_name] or [
            n for n in catalogue if n != object_name
        ]
        picks = rng.permutation(len(others))[: self.config.distractors]
        distractors = [
            build_object(others[int(i)], int(seed) * 31 + k + 1) for k, i in enumerate(picks)
        ]
        return SapienEnvironment(self, self._built, model, region, distractors, rng, int(seed))
