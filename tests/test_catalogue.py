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


GOOD = """thing:
  shape: cube
  materials: [plastic]
  textures: [smooth]
  category: work_tool
  size_m: [0.1, 0.1, 0.1]
  regions: {1: a, 2: b, 3: c}
  graspable: [1]
  affordances: {to_stack: 1, to_hand_over: 2}
  uses:
    office: {to_stack: 0.7, to_hand_over: 0.3}
    closet: {to_stack: 1.0}
  robot_test: false
"""


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("shape: cube", "shape: blob", "class 'thing': field 'shape' has 'blob'"),
        ("graspable: [1]", "graspable: [7]", "graspable"),
        ("graspable: [1]", "color: red\n  graspable: [1]", "unknown field"),
        ("to_hand_over: 2}", "to_hand_over: 5}", "'to_hand_over' has region 5"),
        ("to_hand_over: 0.3", "to_hand_over: 0.2", r"uses.office: shares add up to 0.900"),
        ("to_hand_over: 0.3", "to_hand_over: x", r"uses.office.to_hand_over: share 'x' is not"),
        ("{to_stack: 1.0}", "{to_stack: 1.5}", r"uses.closet.to_stack: share 1.5 is outside"),
        ("{to_stack: 1.0}", "{to_cut: 1.0}", r"uses.closet: 'to_cut' is not among"),
        ("closet:", "garden:", r"uses.garden: unknown location"),
        ("to_stack: 0.7, to_hand_over: 0.3", "to_stack: 1.0", r"\['to_hand_over'\] have no"),
        ("  uses:", "  use:", "unknown field"),
        ("robot_test: false", "robot_test: false\n  yaw_deg: [90]", "'yaw_deg' must be"),
        ("robot_test: false", "robot_test: false\n  yaw_deg: [0, 270]", "spread 0 to 180"),
    ],
)
def test_malformed_catalogue_names_the_class_and_field(
    tmp_path: Path, old: str, new: str, message: str
) -> None:
    path = tmp_path / "cat.yaml"
    assert old in GOOD
    path.write_text(GOOD.replace(old, new))
    with pytest.raises(CatalogueError, match=message):
        load_catalogue(path)
    path.write_text(GOOD)
    assert list(load_catalogue(path)) == ["thing"]


def test_the_orientation_hint_is_read_in_degrees(tmp_path: Path) -> None:
    path = tmp_path / "cat.yaml"
    path.write_text(GOOD)
    assert load_catalogue(path)["thing"].yaw == (0.0, np.pi)  # any yaw by default
    path.write_text(GOOD.replace("robot_test: false", "robot_test: false\n  yaw_deg: [-90, 30]"))
    assert load_catalogue(path)["thing"].yaw == pytest.approx((-np.pi / 2, np.pi / 6))
    mug = load_catalogue()["mug"]
    assert mug.yaw == pytest.approx((-np.pi / 2, np.pi / 6))  # its handle to the robot's right


def test_expected_and_acceptable_tasks_come_from_the_shares(tmp_path: Path) -> None:
    path = tmp_path / "cat.yaml"
    path.write_text(GOOD)
    thing = load_catalogue(path)["thing"]
    assert thing.locations == ("office", "closet")
    assert thing.expected_at("office") == ("to_stack",)
    assert thing.acceptable_at("office") == ("to_stack", "to_hand_over")
    assert thing.acceptable_at("closet") == ("to_stack",)
    assert [a.name for a in thing.affordances_at("closet")] == ["to_stack"]
    assert thing.region_of("to_hand_over") == 2 and thing.region_of("to_cut") is None
    mug = load_catalogue()["mug"]
    assert mug.expected_at("kitchen") == ("to_pour",)
    assert mug.expected_at("office") == ("to_hand_over",)


def test_worlds_draw_answers_by_the_shares() -> None:
    cat = load_catalogue()
    worlds = cat.generate_worlds(4000, np.random.default_rng(1), noise=0.0, classes=["mug"])
    for location in ("kitchen", "office"):
        at = [w.affordance for w in worlds if w.values["location"] == location]
        for aff, share in cat["mug"].shares_at(location).items():
            # binomial standard error at n ~ 1300 is <= 0.014: 4 s.e.
            assert abs(at.count(aff) / len(at) - share) < 0.06, (location, aff)
