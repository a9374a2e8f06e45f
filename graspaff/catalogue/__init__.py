"""graspaff's object catalogue and the questionnaire-like worlds generated from it."""

from __future__ import annotations

import functools
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from graspaff.registry import GraspaffError, UnknownImplementation
from graspaff.types import World

#: The dataset's vocabulary, attribute by attribute.
VOCABULARY: Mapping[str, tuple[str, ...]] = {
    "shape": ("cube", "sphere", "cylinder", "irregular", "elongated"),
    "material": ("plastic", "rubber", "fabric", "glass", "cardboard", "aluminium"),
    "texture": ("smooth", "bumpy", "slippery", "grainy", "fluffy"),
    "category": ("work_tool", "cleaning_tool", "crockery", "cooking_tool", "electronics"),
    "location": (
        "office",
        "kitchen",
        "diningroom",
        "bedroom",
        "bathroom",
        "livingroom",
        "closet",
    ),
}
AFFORDANCES: tuple[str, ...] = (
    "to_clean",
    "to_clip",
    "to_contain",
    "to_cut",
    "to_hand_over",
    "to_pour",
    "to_read",
    "to_screw",
    "to_shake",
    "to_shape",
    "to_squeeze",
    "to_stack",
    "to_write",
)
REGIONS: tuple[int, ...] = (1, 2, 3)
#: An instance takes a class's k-th listed material (texture) with the geometric chance
#: INSTANCE_P (1 - INSTANCE_P)^k, the last one taking the rest (:func:`instance_weights`).
INSTANCE_P = 0.6
#: The smallest share of answers that makes an affordance an acceptable task at a location.
ACCEPTABLE_SHARE = 0.2

#: Scene config names (``+scene=dining_room``) and the dataset's location constants.
SCENE_LOCATIONS: Mapping[str, str] = {
    "office": "office",
    "kitchen": "kitchen",
    "dining_room": "diningroom",
    "bedroom": "bedroom",
    "bathroom": "bathroom",
    "living_room": "livingroom",
    "closet": "closet",
}
#: The scene of each location constant (the inverse of :data:`SCENE_LOCATIONS`).
SCENE_OF_LOCATION: Mapping[str, str] = {loc: scene for scene, loc in SCENE_LOCATIONS.items()}


def instance_weights(n: int) -> list[float]:
    """The chance of each of ``n`` listed materials (or textures) in a generated instance."""
    q = 1.0 - INSTANCE_P
    return [INSTANCE_P * q**i if i < n - 1 else q**i for i in range(n)]


class CatalogueError(GraspaffError):
    """The catalogue file is malformed: the message names the file, class and field."""


@dataclass(frozen=True)
class Affordance:
    """An affordance of a class: the region that serves it and where people name it."""

    name: str
    region: int
    locations: tuple[str, ...]


@dataclass(frozen=True)
class ObjectClass:
    """One catalogue class: attributes, where it is found, what it affords, its regions."""

    name: str
    shape: str
    materials: tuple[str, ...]
    textures: tuple[str, ...]
    category: str
    locations: tuple[str, ...]
    size_m: tuple[float, float, float]
    regions: Mapping[int, str]
    graspable: tuple[int, ...]
    affordances: tuple[Affordance, ...]
    uses: Mapping[str, Mapping[str, float]]
    robot_test: bool
    # where the class's features face when it is set down (radians about the vertical, 0 with
    # its +x end towards the robot): a nominal yaw and a spread either side of it
    yaw: tuple[float, float] = (0.0, float(np.pi))

    def affordances_at(self, location: str) -> tuple[Affordance, ...]:
        """The affordances people name for this class at ``location`` (a share above 0)."""
        return tuple(a for a in self.affordances if location in a.locations)

    def shares_at(self, location: str) -> Mapping[str, float]:
        """{affordance: share of people naming it} at ``location`` (empty where not found)."""
        return self.uses.get(location, {})

    def expected_at(self, location: str) -> tuple[str, ...]:
        """The expected task at ``location``: the affordance(s) with the largest share."""
        shares = self.shares_at(location)
        if not shares:
            return ()
        top = max(shares.values())
        return tuple(a for a, s in shares.items() if s == top)

    def acceptable_at(self, location: str, threshold: float = ACCEPTABLE_SHARE) -> tuple[str, ...]:
        """The affordances with a share of at least ``threshold`` at ``location``."""
        return tuple(a for a, s in self.shares_at(location).items() if s >= threshold)

    def region_of(self, affordance: str) -> int | None:
        """The region the catalogue gives for ``affordance``, None if the class lacks it."""
        return next((a.region for a in self.affordances if a.name == affordance), None)

    def values(
        self, location: str, material: str | None = None, texture: str | None = None
    ) -> dict[str, str]:
        """Attribute values of an instance (its most common material and texture by default)."""
        return {
            "shape": self.shape,
            "material": material or self.materials[0],
            "texture": texture or self.textures[0],
            "category": self.category,
            "location": location,
        }


class Catalogue(Mapping[str, ObjectClass]):
    """The object classes by name; unknown names raise with the list of available ones."""

    def __init__(self, classes: Sequence[ObjectClass], source: str = "<catalogue>") -> None:
        self._classes = {c.name: c for c in classes}
        self.source = source

    def __getitem__(self, name: str) -> ObjectClass:
        try:
            return self._classes[name]
        except KeyError:
            raise UnknownImplementation("object", name, sorted(self._classes)) from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._classes)

    def __len__(self) -> int:
        return len(self._classes)

    def robot_test_classes(self) -> list[ObjectClass]:
        return [c for c in self._classes.values() if c.robot_test]

    def generate_worlds(
        self,
        n: int,
        rng: np.random.Generator,
        *,
        noise: float = 0.1,
        classes: Sequence[str] | None = None,
    ) -> list[World]:
        """``n`` questionnaire-like worlds: a participant sees an instance of a class in one of
        its locations (uniformly) and names an affordance, drawn by the class's shares at that
        location, and the region that serves it.

        With probability ``noise`` the answer is an annotator slip: another affordance of the
        same class, or a neighbouring region.  Reproducible from ``rng``.
        """
        names = list(classes) if classes is not None else list(self._classes)
        worlds = []
        for _ in range(n):
            c = self[names[rng.integers(len(names))]]
            location = c.locations[rng.integers(len(c.locations))]
            shares = c.shares_at(location)
            p = np.array(list(shares.values()))
            aff_name = list(shares)[int(rng.choice(len(p), p=p / p.sum()))]
            aff = next(a for a in c.affordances if a.name == aff_name)
            region = aff.region
            if rng.random() < noise:
                if rng.random() < 0.5:
                    aff = c.affordances[rng.integers(len(c.affordances))]
                    region = aff.region
                else:
                    region = int(rng.choice([r for r in REGIONS if r != region]))
            material = c.materials[min(rng.geometric(INSTANCE_P) - 1, len(c.materials) - 1)]
            texture = c.textures[min(rng.geometric(INSTANCE_P) - 1, len(c.textures) - 1)]
            worlds.append(World(c.values(location, material, texture), aff.name, str(region)))
        return worlds


def load_catalogue(path: str | Path | None = None) -> Catalogue:
    """The catalogue from ``path`` (YAML), or graspaff's embedded one (read once a process:
    a catalogue is read-only)."""
    if path is None:
        return _embedded_catalogue()
    return parse_catalogue(Path(path).read_text(), str(path))


@functools.cache
def _embedded_catalogue() -> Catalogue:
    text = resources.files("graspaff.catalogue").joinpath("objects.yaml").read_text()
    return parse_catalogue(text, "graspaff/catalogue/objects.yaml")


def parse_catalogue(text: str, source: str) -> Catalogue:
    """A catalogue from its YAML ``text``; errors name ``source``."""
    try:
        raw = yaml.load(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    except yaml.YAMLError as exc:
        raise CatalogueError(f"{source}: not valid YAML: {exc}") from None
    if not isinstance(raw, dict):
        raise CatalogueError(f"{source}: expected a mapping of class names to classes")
    return Catalogue([_parse_class(source, name, spec) for name, spec in raw.items()], source)


def _parse_class(source: str, name: str, spec: Any) -> ObjectClass:
    where = f"{source}: class {name!r}"
    if not isinstance(spec, dict):
        raise CatalogueError(f"{where}: expected a mapping of fields")
    expected = {
        "shape",
        "materials",
        "textures",
        "category",
        "size_m",
        "regions",
        "graspable",
        "affordances",
        "uses",
        "robot_test",
    }
    optional = {"yaw_deg"}
    if unknown := set(spec) - expected - optional:
        raise CatalogueError(
            f"{where}: unknown field(s) {sorted(unknown)}; expected {sorted(expected | optional)}"
        )
    if missing := expected - set(spec):
        raise CatalogueError(f"{where}: missing field(s) {sorted(missing)}")

    def vocab(field: str, attribute: str, value: Any) -> str:
        if value not in VOCABULARY[attribute]:
            raise CatalogueError(
                f"{where}: field {field!r} has {value!r}; expected one of {VOCABULARY[attribute]}"
            )
        return str(value)

    def vocab_list(field: str, attribute: str) -> tuple[str, ...]:
        values = spec[field]
        if not isinstance(values, list) or not values:
            raise CatalogueError(f"{where}: field {field!r} must be a non-empty list")
        return tuple(vocab(field, attribute, v) for v in values)

    if not isinstance(spec["regions"], dict):
        raise CatalogueError(f"{where}: field 'regions' must map regions {REGIONS} to names")
    regions = {int(k): str(v) for k, v in spec["regions"].items()}
    if set(regions) != set(REGIONS):
        raise CatalogueError(f"{where}: field 'regions' must name regions {REGIONS}")
    graspable = tuple(int(r) for r in spec["graspable"])
    if not set(graspable) <= set(REGIONS):
        raise CatalogueError(f"{where}: field 'graspable' must list regions among {REGIONS}")
    if not isinstance(spec["affordances"], dict) or not spec["affordances"]:
        raise CatalogueError(f"{where}: field 'affordances' must map affordances to regions")
    region_of: dict[str, int] = {}
    for aff_name, region in spec["affordances"].items():
        if aff_name not in AFFORDANCES:
            raise CatalogueError(f"{where}: affordance {aff_name!r}; expected one of {AFFORDANCES}")
        if region not in REGIONS:
            raise CatalogueError(
                f"{where}: affordance {aff_name!r} has region {region!r}; expected one of {REGIONS}"
            )
        region_of[aff_name] = int(region)
    uses = _parse_uses(where, spec["uses"], region_of)
    locations = tuple(uses)
    affordances = [
        Affordance(name, region, tuple(loc for loc in locations if uses[loc].get(name, 0) > 0))
        for name, region in region_of.items()
    ]
    if unused := [a.name for a in affordances if not a.locations]:
        raise CatalogueError(f"{where}: affordance(s) {unused} have no share at any location")
    size = tuple(float(v) for v in spec["size_m"])
    if len(size) != 3 or min(size) <= 0:
        raise CatalogueError(f"{where}: field 'size_m' must be three positive lengths in metres")
    yaw = spec.get("yaw_deg", [0.0, 180.0])
    if (
        not isinstance(yaw, list)
        or len(yaw) != 2
        or not all(isinstance(v, (int, float)) for v in yaw)
        or not 0 <= yaw[1] <= 180
    ):
        raise CatalogueError(
            f"{where}: field 'yaw_deg' must be [nominal, spread] in degrees, spread 0 to 180"
        )
    return ObjectClass(
        name=name,
        shape=vocab("shape", "shape", spec["shape"]),
        materials=vocab_list("materials", "material"),
        textures=vocab_list("textures", "texture"),
        category=vocab("category", "category", spec["category"]),
        locations=locations,
        size_m=(size[0], size[1], size[2]),
        regions=regions,
        graspable=graspable,
        affordances=tuple(affordances),
        uses=uses,
        robot_test=bool(spec["robot_test"]),
        yaw=(float(np.deg2rad(yaw[0])), float(np.deg2rad(yaw[1]))),
    )


def _parse_uses(where: str, raw: Any, region_of: Mapping[str, int]) -> dict[str, dict[str, float]]:
    """The ``uses`` table: {location: {affordance: share}}, each location's shares adding to 1."""
    if not isinstance(raw, dict) or not raw:
        raise CatalogueError(
            f"{where}: field 'uses' must map each location to {{affordance: share}}"
        )
    uses: dict[str, dict[str, float]] = {}
    for location, shares in raw.items():
        at = f"{where}: uses.{location}"
        if location not in VOCABULARY["location"]:
            raise CatalogueError(
                f"{at}: unknown location; expected one of {VOCABULARY['location']}"
            )
        if not isinstance(shares, dict) or not shares:
            raise CatalogueError(f"{at}: expected a mapping {{affordance: share}}")
        parsed: dict[str, float] = {}
        for aff, share in shares.items():
            if aff not in region_of:
                raise CatalogueError(
                    f"{at}: {aff!r} is not among the class's affordances {sorted(region_of)}"
                )
            if isinstance(share, bool) or not isinstance(share, int | float):
                raise CatalogueError(f"{at}.{aff}: share {share!r} is not a number")
            if not 0.0 <= float(share) <= 1.0:
                raise CatalogueError(f"{at}.{aff}: share {share} is outside 0-1")
            parsed[aff] = float(share)
        total = sum(parsed.values())
        if abs(total - 1.0) > 1e-6:
            raise CatalogueError(f"{at}: shares add up to {total:.3f}; expected 1")
        uses[location] = parsed
    return uses
