"""The helpers that stand in for a numpy call give numpy's result to the last bit: the stages
use them for speed only, so that a speed-up cannot move a region or a pose."""

import numpy as np
import pytest
from graspaff_perception.frames import mask_pixels
from graspaff_perception.geometry import (
    _covariance,
    euclidean_clusters,
    finite_rows,
    group_boxes,
    median,
    percentile,
    row_norms,
)
from graspaff_perception.patches.decompose import (
    _centre_distances,
    _first_in_group,
    _first_min,
    _sq_dist,
)
from graspaff_perception.refine import _row_reduce


def _samples(rng: np.random.Generator) -> list[np.ndarray]:
    """1-D samples of many lengths, some with repeated values."""
    out = []
    for n in [*range(1, 20), 64, 101, 1000]:
        out += [rng.normal(size=n), np.round(rng.normal(size=n), 1)]
    return out


def test_percentile_and_median_are_numpys() -> None:
    rng = np.random.default_rng(0)
    for x in _samples(rng):
        for q in (0.0, 1.0, 2.0, 37.5, 50.0, 98.0, 99.0, 100.0):
            got = percentile(x, q)
            assert isinstance(got, float)
            assert got == np.percentile(x, q)
        np.testing.assert_array_equal(percentile(x, [2.0, 98.0]), np.percentile(x, [2.0, 98.0]))
        assert median(x) == np.median(x)
    with_nan = np.array([1.0, np.nan, 3.0])
    assert np.isnan(percentile(with_nan, 50)) and np.isnan(median(with_nan))


def test_row_helpers_are_numpys() -> None:
    rng = np.random.default_rng(1)
    x = rng.normal(size=(500, 3))
    np.testing.assert_array_equal(row_norms(x), np.linalg.norm(x, axis=1))
    np.testing.assert_array_equal(row_norms(x[:, :2]), np.linalg.norm(x[:, :2], axis=1))
    bad = x.copy()
    bad[[3, 70, 400], [0, 1, 2]] = [np.nan, np.inf, -np.inf]
    np.testing.assert_array_equal(finite_rows(bad), np.isfinite(bad).all(axis=1))
    np.testing.assert_array_equal(_sq_dist(x, x[::-1]), ((x - x[::-1]) ** 2).sum(1))
    group = rng.integers(0, 7, 500)
    centres = rng.normal(size=(7, 4, 3))
    np.testing.assert_array_equal(
        _centre_distances(x, centres, group), ((x[:, None, :] - centres[group]) ** 2).sum(-1).T
    )
    z = rng.normal(size=(500, 3))
    np.testing.assert_array_equal(_row_reduce(np.maximum, z), z.max(axis=1))
    np.testing.assert_array_equal(_row_reduce(np.add, z), z.sum(axis=1))
    for n in (2, 3, 50, 2000):
        d = rng.normal(size=(3, n)) * [[1.0], [10.0], [0.1]] + 5.0
        np.testing.assert_array_equal(_covariance(d), np.cov(d))


def test_argmin_and_first_in_group_take_the_first_of_equals() -> None:
    rng = np.random.default_rng(2)
    for k in (1, 2, 4):
        d = rng.integers(0, 3, size=(k, 300)).astype(float)  # many ties
        np.testing.assert_array_equal(_first_min(d), np.argmin(d, axis=0))
    for n_groups in (1, 3, 40):
        group = rng.integers(0, n_groups, 500)
        group[:n_groups] = np.arange(n_groups)
        for key in (rng.random(500), np.round(rng.random(500), 1)):
            want = np.lexsort((key, group))  # a stable sort: lowest index among equal keys
            want = want[np.searchsorted(group[want], np.arange(n_groups))]
            np.testing.assert_array_equal(_first_in_group(group, n_groups, key), want)


def test_patch_boxes_leave_empty_patches_unbounded() -> None:
    rng = np.random.default_rng(3)
    values = rng.normal(size=(200, 3))
    patch = rng.choice([0, 1, 3], 200)  # patch 2 and 4 are empty
    lo, hi = group_boxes(patch, 5, values)
    for p in range(5):
        if p in (2, 4):
            assert np.all(lo[p] == np.inf) and np.all(hi[p] == -np.inf)
        else:
            np.testing.assert_array_equal(lo[p], values[patch == p].min(axis=0))
            np.testing.assert_array_equal(hi[p], values[patch == p].max(axis=0))


def test_mask_pixels_are_nonzeros() -> None:
    rng = np.random.default_rng(4)
    mask = rng.random((48, 64)) < 0.3
    for got, want in zip(mask_pixels(mask), np.nonzero(mask), strict=True):
        np.testing.assert_array_equal(got, want)
    assert all(len(a) == 0 for a in mask_pixels(np.zeros((4, 5), bool)))


@pytest.mark.parametrize("scale", [0.05, 0.3, 1.0])
def test_euclidean_clusters_are_the_radius_graphs_components(scale: float) -> None:
    """Against a plain flood fill over all pairs within the radius: the same pieces, each in
    index order, largest first (equal sizes in the order of their first point)."""
    rng = np.random.default_rng(5)
    points = rng.random((300, 3)) * scale
    radius = 0.04
    near = np.linalg.norm(points[:, None] - points[None], axis=-1) <= radius
    seen = np.zeros(len(points), bool)
    pieces = []
    for start in range(len(points)):
        if seen[start]:
            continue
        piece, todo = {start}, [start]
        seen[start] = True
        while todo:
            for j in np.flatnonzero(near[todo.pop()] & ~seen):
                seen[j] = True
                piece.add(int(j))
                todo.append(int(j))
        pieces.append(np.array(sorted(piece)))
    want = sorted(pieces, key=len, reverse=True)
    got = euclidean_clusters(points, radius)
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        np.testing.assert_array_equal(g, w)
    assert all(len(c) >= 3 for c in euclidean_clusters(points, radius, 3))
