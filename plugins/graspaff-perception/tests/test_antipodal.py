"""``grasp_pose=antipodal`` on synthetic observed clouds (what a camera above and in front of
the object sees: the top and the front, never the back or the far sides)."""

import numpy as np
import pytest
from graspaff_perception.antipodal import (
    Antipodal,
    AntipodalConfig,
    height_labels,
    observed_surface,
)
from graspaff_perception.synthetic import blank_frame

from graspaff.registry import ConfigError
from graspaff.types import GraspScene, Gripper, GripperPose, NoResult, Region, Regions

EYE = (-0.5, 0.0, 0.5)  # the camera: behind (-x) and above the object
PR2 = Gripper(max_opening_m=0.09, tip_reach_m=0.0193, tip_reach_k=1.87, approach_xy=(-0.4, 0.0))


def seen_box(length: float, width: float, height: float, step: float = 0.003) -> np.ndarray:
    """The faces of a box on the support z = 0 that a camera at EYE sees: the top and the
    front (-x) face, sampled on a grid."""
    xs = np.arange(-length / 2, length / 2 + 1e-9, step)
    ys = np.arange(-width / 2, width / 2 + 1e-9, step)
    zs = np.arange(0.0, height + 1e-9, step)
    top = np.array([(x, y, height) for x in xs for y in ys])
    front = np.array([(-length / 2, y, z) for y in ys for z in zs])
    return np.concatenate([top, front])


def box_scene(length: float, width: float, height: float, split: float) -> GraspScene:
    """A box whose points above ``split`` are region 1 and the rest region 2."""
    pts = seen_box(length, width, height)
    upper = pts[:, 2] >= split
    regions = Regions(
        {1: Region(1, pts[upper]), 2: Region(2, pts[~upper])}, object_points=pts, support_z=0.0
    )
    return GraspScene(regions, PR2)


def stage(**changes: float) -> Antipodal:
    return Antipodal(AntipodalConfig(**changes))  # type: ignore[arg-type]


def test_a_narrow_box_is_closed_on_across_its_width_from_above() -> None:
    scene = box_scene(0.16, 0.05, 0.06, split=0.03)
    got = stage()(scene.regions.regions[1], blank_frame(eye=EYE), scene)
    assert isinstance(got, list) and got and all(isinstance(p, GripperPose) for p in got)
    best = got[0]
    np.testing.assert_allclose(best.approach, [0, 0, -1], atol=1e-6)
    assert abs(best.rotation[:, 1] @ [0, 1, 0]) > 0.95  # across the 5 cm width
    assert best.width == pytest.approx(0.05, abs=0.004)
    assert abs(best.position[1]) < 0.005  # centred on the chord, hidden far side included
    # the closed fingertips stay above the support
    assert best.position[2] - PR2.tip_reach_m + 1.87 * best.width**2 > 0.0


def test_the_unseen_sides_drop_to_the_support_with_outward_normals() -> None:
    scene = box_scene(0.16, 0.05, 0.04, split=0.03)
    surface = observed_surface(scene, np.asarray(EYE), AntipodalConfig())
    seen = len(scene.regions.object_points)  # type: ignore[arg-type]
    hidden = surface.points[seen:]
    normals = surface.normals[seen:]  # type: ignore[index]
    far = hidden[:, 1] > 0.02  # the far (+y) side, which the camera does not see
    assert far.sum() > 50
    assert hidden[far, 2].min() < 0.01 and hidden[far, 2].max() <= 0.04
    assert np.median(normals[far] @ [0, 1, 0]) > 0.9
    # below the split the hidden side belongs to region 2, above it to region 1
    labels = surface.labels[seen:][far]
    assert set(labels[hidden[far, 2] < 0.025]) == {2}
    assert set(labels[hidden[far, 2] > 0.035]) == {1}


def test_height_labels_keep_the_source_where_its_band_reaches() -> None:
    pts = np.array([[0, 0, z] for z in np.linspace(0, 0.1, 40)])
    labels = np.where(pts[:, 2] > 0.05, 1, 2)
    got = height_labels(np.array([0.08, 0.02, 0.06]), np.array([1, 1, 2]), pts, labels)
    assert got.tolist() == [1, 2, 1]


def test_a_box_wider_than_the_gripper_every_way_has_no_grasp() -> None:
    scene = box_scene(0.16, 0.12, 0.03, split=0.02)
    got = stage()(scene.regions.regions[1], blank_frame(eye=EYE), scene)
    assert isinstance(got, NoResult) and got.stage == "extractGraspPose"
    assert got.reason == "too_wide"


def test_too_few_points_is_a_typed_no_result() -> None:
    scene = box_scene(0.16, 0.05, 0.04, split=0.03)
    got = stage()(Region(1, np.zeros((4, 3))), blank_frame(eye=EYE), scene)
    assert isinstance(got, NoResult) and got.reason == "patch too small"


def test_the_stage_reads_no_simulator_truth() -> None:
    frame = blank_frame(eye=EYE)
    assert frame.truth is None and frame.target_id == 0
    assert Antipodal(AntipodalConfig()).simulator_truth == ()


def test_a_wider_gripper_grasps_what_a_narrow_one_cannot() -> None:
    scene = box_scene(0.16, 0.07, 0.04, split=0.03)
    narrow = GraspScene(scene.regions, Gripper(0.06, 0.0193, 1.87, approach_xy=(-0.4, 0.0)))
    assert isinstance(stage()(scene.regions.regions[1], blank_frame(eye=EYE), narrow), NoResult)
    assert isinstance(stage()(scene.regions.regions[1], blank_frame(eye=EYE), scene), list)


@pytest.mark.parametrize(
    ("field", "value"),
    [("normal_neighbours", 2), ("antipodal_cos", 1.5), ("min_contact_fraction", -0.1)],
)
def test_bad_settings_are_refused_naming_the_field(field: str, value: float) -> None:
    with pytest.raises(ConfigError, match=field):
        stage(**{field: value})
