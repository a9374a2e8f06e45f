from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from graspaff.catalogue import AFFORDANCES, VOCABULARY, CatalogueError, load_catalogue
from graspaff.registry import UnknownImplementation

ROBOT_TEST = {
    "mug",
    "cup",
    "bowl",
    "bottle",
    "knife",
    "scissors",
    "stapler",
    "pen",
    "book",
    "remote",
    "sponge",
    "brush",
    "ball",
    "box",
    "spatula",
    "screwdriver",
}


def test_embedded_catalogue_has_the_30_classes_and_the_16_robot_test_ones() -> None:
    cat = load_catalogue()
    assert len(cat) == 30
    assert {c.name for c in cat.robot_test_classes()} == ROBOT_TEST
    for c in cat.values():
        assert c.graspable, c.name
        assert all(a.region in (1, 2, 3) for a in c.affordances)
        assert set(c.affordances_at(c.locations[0])) <= set(c.affordances)


def test_unknown_class_lists_the_available_ones() -> None:
    with pytest.raises(UnknownImplementation, match="available: ball, book"):
        load_catalogue()["teapot"]


def test_generated_worlds_are_reproducible_and_in_vocabulary() -> None:
    cat = load_catalogue()
    a = cat.generate_worlds(200, np.random.default_rng(3))
    assert a == cat.generate_worlds(200, np.random.default_rng(3))
    for w in a:
        for attribute, value in w.values.items():
            assert value in VOCABULARY[attribute]
        assert w.affordance in AFFORDANCES and w.region in {"1", "2", "3"}
    clean = cat.generate_worlds(300, np.random.default_rng(0), noise=0.0)
    for w in clean:
        matching = [
            c
            for c in cat.values()
            if c.values(w.values["location"], w.values["material"], w.values["texture"]) == w.values
        ]
        assert any(
            (w.affordance, int(w.region))
            in {(a.name, a.region) for a in c.affordances_at(w.values["location"])}
            for c in matching
        )


@pytest.mark.parametrize(
    ("patch", "message"),
    [
        ("shape: cube", "class 'thing': field 'shape' has 'blob'"),
        ("graspable: [1]", "graspable"),
        ("color: red\n  graspable: [1]", "unknown field"),
    ],
)
def test_malformed_catalogue_names_the_class_and_field(
    tmp_path: Path, patch: str, message: str
) -> None:
    good = """thing:
  shape: cube
  materials: [plastic]
  textures: [smooth]
  category: work_tool
  locations: [office]
  size_m: [0.1, 0.1, 0.1]
  regions: {1: a, 2: b, 3: c}
  graspable: [1]
  affordances: {to_stack: {region: 1}}
  robot_test: false
"""
    bad = {
        "shape: cube": good.replace("shape: cube", "shape: blob"),
        "graspable: [1]": good.replace("graspable: [1]", "graspable: [7]"),
    }.get(patch, good.replace("graspable: [1]", patch))
    path = tmp_path / "cat.yaml"
    path.write_text(bad)
    with pytest.raises(CatalogueError, match=message):
        load_catalogue(path)
    path.write_text(good)
    assert list(load_catalogue(path)) == ["thing"]
