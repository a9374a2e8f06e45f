"""graspaff.metrics: the region Hausdorff metric and the labelled-mesh ground truth."""

from __future__ import annotations

import numpy as np
import pytest

from graspaff.metrics import (
    MISSING,
    SHAPE_CONTEXT,
    bbox_diagonal,
    hausdorff,
    mesh_region_points,
    normalised_hausdorff,
    rectangle_hausdorff,
    region_hausdorff,
    region_rectangle_hausdorff,
)

# a unit square in z = 0 as two triangles facing +z (region 1) and -z (region 2)
SQUARE_V = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
SQUARE_F = np.array([[0, 1, 2], [0, 2, 3], [0, 2, 1], [0, 3, 2]])
SQUARE_R = np.array([1, 1, 2, 2])


def test_hausdorff_by_hand() -> None:
    a = np.array([[0.0, 0, 0], [1, 0, 0]])
    b = np.array([[0.0, 0, 0], [3, 0, 0]])
    assert hausdorff(a, b) == pytest.approx(2.0)
    assert hausdorff(a, a) == 0.0
    assert hausdorff(np.zeros((0, 3)), np.zeros((0, 3))) == 0.0
    assert bbox_diagonal(b) == pytest.approx(3.0)
    assert normalised_hausdorff(a, np.repeat(b, 3, axis=0), 4.0) == pytest.approx(0.5)
    assert normalised_hausdorff(np.zeros((0, 3)), b, 1.0) == MISSING
    assert normalised_hausdorff(a, b * 10, 1.0) == MISSING  # clipped


def test_region_hausdorff_scores_missing_regions_one() -> None:
    obj = np.array([[0.0, 0, 0], [2, 0, 0]])
    truth = {1: np.zeros((5, 3)), 2: np.full((5, 3), 1.0)}
    got = region_hausdorff({1: np.zeros((3, 3))}, truth, obj)
    assert got == {1: 0.0, 2: MISSING}


def test_a_region_the_truth_shows_by_few_points_is_forgiven_when_missed_and_scored_when_found():
    obj = np.array([[0.0, 0, 0], [4, 0, 0]])  # bbox diagonal 4
    few = np.array([[0.0, 0, 0], [1, 0, 0]])  # 2 true points: under min_points (5)
    truth = {1: np.zeros((5, 3)), 2: few}
    pred = {1: np.zeros((5, 3))}
    assert region_hausdorff(pred, truth, obj) == {1: 0.0}  # region 2 missed: not scored
    found = {**pred, 2: np.array([[0.0, 0, 0], [3, 0, 0]])}  # 2 units from (1, 0, 0)
    assert region_hausdorff(found, truth, obj) == {1: 0.0, 2: pytest.approx(0.5)}
    absent = {**pred, 3: np.zeros((5, 3))}  # predicted, no true point at all
    assert region_hausdorff(absent, truth, obj) == {1: 0.0, 3: MISSING}
    # the rectangles alike: region 2's true rectangle [0, 1] x [0, 0] against [0, 3] x [0, 0]
    flat = {r: p[:, :2] for r, p in truth.items()}
    got = region_rectangle_hausdorff({r: p[:, :2] for r, p in found.items()}, flat, obj[:, :2])
    assert got == {1: 0.0, 2: pytest.approx(0.5)}
    assert region_rectangle_hausdorff({1: flat[1]}, flat, obj[:, :2]) == {1: 0.0}


def test_rectangle_hausdorff() -> None:
    r = np.array([[0.0, 0], [1, 1]])
    s = np.array([[0.0, 0], [3, 1]])
    assert rectangle_hausdorff(r, s) == pytest.approx(2.0)


def test_mesh_region_points_are_on_the_region_and_culled_by_viewpoint() -> None:
    pose = np.eye(4)
    pose[:3, 3] = [1.0, 2.0, 3.0]
    rng = np.random.default_rng(0)
    pts = mesh_region_points(SQUARE_V, SQUARE_F, SQUARE_R, 1, pose, n=200, rng=rng)
    assert pts.shape == (200, 3)
    assert np.allclose(pts[:, 2], 3.0)
    assert (pts[:, :2] >= [1, 2]).all() and (pts[:, :2] <= [2, 3]).all()
    above = np.array([1.5, 2.5, 10.0])
    assert len(mesh_region_points(SQUARE_V, SQUARE_F, SQUARE_R, 1, pose, rng=rng, view_from=above))
    hidden = mesh_region_points(SQUARE_V, SQUARE_F, SQUARE_R, 2, pose, rng=rng, view_from=above)
    assert hidden.shape == (0, 3)  # faces -z: not seen from above
    assert mesh_region_points(SQUARE_V, SQUARE_F, SQUARE_R, 3, pose, rng=rng).shape == (0, 3)


def test_shape_contexts_cover_the_catalogue_shapes() -> None:
    from graspaff.catalogue import VOCABULARY

    assert set(SHAPE_CONTEXT) == set(VOCABULARY["shape"])
    assert SHAPE_CONTEXT["elongated"] == "irregular"
    assert set(SHAPE_CONTEXT.values()) == {"cubic", "cylindrical", "irregular", "spherical"}
