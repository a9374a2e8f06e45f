"""graspaff's object catalogue and the questionnaire-like worlds generated from it."""

from __future__ import annotations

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


class CatalogueError(GraspaffError):
    """The catalogue file is malformed: the message names the file, class and field."""


@dataclass(frozen=True)
class Affordance:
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
    robot_test: bool

    def affordances_at(self, location: str) -> tuple[Affordance, ...]:
        """The affordances this class has where it is found at ``location``."""
        return tuple(a for a in self.affordances if location in a.locations)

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
        its locations and names one affordance it has there and the region that serves it.

        With probability ``noise`` the answer is an annotator slip: another affordance of the
        same class, or a neighbouring region.  Reproducible from ``rng``.
        """
        names = list(classes) if classes is not None else list(self._classes)
        worlds = []
        for _ in range(n):
            c = self[names[rng.integers(len(names))]]
            location = c.locations[rng.integers(len(c.locations))]
            options = c.affordances_at(location) or c.affordances
            aff = options[rng.integers(len(options))]
            region = aff.region
            if rng.random() < noise:
                if rng.random() < 0.5:
                    aff = c.affordances[rng.integers(len(c.affordances))]
                    region = aff.region
                else:
                    region = int(rng.choice([r for r in REGIONS if r != region]))
            material = c.materials[min(rng.geometric(0.6) - 1, len(c.materials) - 1)]
            texture = c.textures[min(rng.geometric(0.6) - 1, len(c.textures) - 1)]
            worlds.append(World(c.values(location, material, texture), aff.name, str(region)))
        return worlds


def load_catalogue(path: str | Path | None = None) -> Catalogue:
    """The catalogue from ``path`` (YAML), or graspaff's embedded one."""
    if path is None:
        text = resources.files("graspaff.catalogue").joinpath("objects.yaml").read_text()
        source = "graspaff/catalogue/objects.yaml"
    else:
        source = str(path)
        text = Path(path).read_text()
    try:
        raw = yaml.safe_load(text)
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
        "locations",
        "size_m",
        "regions",
        "graspable",
        "affordances",
        "robot_test",
    }
    if unknown := set(spec) - expected:
        raise CatalogueError(
            f"{where}: unknown field(s) {sorted(unknown)}; expected {sorted(expected)}"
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

    locations = vocab_list("locations", "location")
    regions = {int(k): str(v) for k, v in spec["regions"].items()}
    if set(regions) != set(REGIONS):
        raise CatalogueError(f"{where}: field 'regions' must name regions {REGIONS}")
    graspable = tuple(int(r) for r in spec["graspable"])
    if not set(graspable) <= set(REGIONS):
        raise CatalogueError(f"{where}: field 'graspable' must list regions among {REGIONS}")
    affordances = []
    for aff_name, aff in spec["affordances"].items():
        if aff_name not in AFFORDANCES:
            raise CatalogueError(f"{where}: affordance {aff_name!r}; expected one of {AFFORDANCES}")
        region = int(aff["region"])
        if region not in REGIONS:
            raise CatalogueError(f"{where}: affordance {aff_name!r} has region {region}")
        aff_locations = tuple(
            vocab("affordances", "location", v) for v in aff.get("locations", locations)
        )
        if not set(aff_locations) <= set(locations):
            raise CatalogueError(
                f"{where}: affordance {aff_name!r} lists a location the class is not found in"
            )
        affordances.append(Affordance(aff_name, region, aff_locations))
    size = tuple(float(v) for v in spec["size_m"])
    if len(size) != 3 or min(size) <= 0:
        raise CatalogueError(f"{where}: field 'size_m' must be three positive lengths in metres")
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
        robot_test=bool(spec["robot_test"]),
    )
