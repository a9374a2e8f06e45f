import numpy as np
import pytest
from graspaff_perception.metrics import (
    MISSING,
    hausdorff,
    rectangle,
    rectangle_hausdorff,
    region_hausdorff,
    region_rectangle_hausdorff,
)


def test_hausdorff_hand_computed() -> None:
    a = np.array([[0.0, 0, 0], [1, 0, 0]])
    b = np.array([[0.0, 0, 0], [1, 0, 0], [1, 2, 0]])
    # a ⊂ b so h(a, b) = 0; h(b, a) = dist((1,2,0), a) = 2
    assert hausdorff(a, b) == pytest.approx(2.0)
    assert hausdorff(b, a) == pytest.approx(2.0)
    assert hausdorff(a, a) == 0.0
    # shifted copy: every point's nearest is its shifted twin at distance 0.3
    assert hausdorff(a, a + np.array([0, 0.3, 0])) == pytest.approx(0.3)
    assert hausdorff(a, np.zeros((0, 3))) == np.inf


def test_rectangle_hausdorff_hand_computed() -> None:
    r = np.array([[0.0, 0.0], [2.0, 1.0]])
    s = np.array([[0.0, 0.0], [3.0, 1.0]])
    # the corner (3, 0) of s is 1 from r; r lies inside s
    assert rectangle_hausdorff(r, s) == pytest.approx(1.0)
    t = np.array([[3.0, 4.0], [4.0, 5.0]])
    # farthest corner of t from r: (4, 5), at distance sqrt(2^2 + 4^2); of r from t: (0,0) at 5
    assert rectangle_hausdorff(r, t) == pytest.approx(max(np.hypot(2, 4), 5.0))
    np.testing.assert_allclose(rectangle(np.array([[1.0, 5], [3, 2], [2, 4]])), [[1, 2], [3, 5]])


def test_region_hausdorff_normalised_and_missing() -> None:
    obj = np.array([[0.0, 0, 0], [3, 4, 0]])  # bbox diagonal 5
    g1 = np.array([[0.0, 0, 0]] * 5)
    truth = {1: g1, 2: np.array([[3.0, 4, 0]] * 5)}
    pred = {1: np.array([[1.0, 0, 0]]), 3: np.array([[3.0, 4, 0]])}
    d = region_hausdorff(pred, truth, obj)
    assert d[1] == pytest.approx(1 / 5)
    assert d[2] == MISSING  # in the truth, not predicted
    assert d[3] == MISSING  # predicted, not in the truth


def test_region_rectangle_hausdorff() -> None:
    obj2d = np.array([[0.0, 0], [6, 8]])  # diagonal 10
    truth = {1: np.array([[0.0, 0], [2, 1]] * 3)}
    pred = {1: np.array([[0.0, 0], [3, 1]])}
    assert region_rectangle_hausdorff(pred, truth, obj2d)[1] == pytest.approx(0.1)
