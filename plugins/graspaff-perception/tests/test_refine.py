import dataclasses

import numpy as np
import pytest
from graspaff_perception.patches.decompose import Decomposition
from graspaff_perception.patches.features import (
    N_POINT_DISTANCES,
    N_POINT_FEATURES,
    context_inputs,
    point_distances,
    point_features,
)
from graspaff_perception.refine import (
    PointEnsemble,
    PointMlp,
    PointTrees,
    fit_point_ensemble,
    fit_point_mlp,
    fit_point_trees,
    trees_from_sklearn,
    unsure_points,
)


def test_numpy_mlp_matches_its_training_and_round_trips(tmp_path) -> None:
    rng = np.random.default_rng(0)
    x = np.vstack([rng.normal(m, 0.4, (150, 5)) for m in (0, 2, 4)])
    y = np.repeat([1, 2, 3], 150)
    mlp = fit_point_mlp(x, y, hidden=(16,), max_iter=200, batch_size=32)
    assert (mlp.predict(x) == y).mean() > 0.97
    path = tmp_path / "r.npz"
    PointEnsemble((mlp,)).save(path, {"note": "test"})
    back, meta = PointEnsemble.load(path)
    assert meta == {"note": "test"} and len(back.members) == 1
    np.testing.assert_array_equal(back.predict(x), mlp.predict(x))
    prob = mlp.probabilities(x)
    np.testing.assert_allclose(prob.sum(axis=1), 1.0)
    np.testing.assert_array_equal(mlp.classes[prob.argmax(axis=1)], mlp.predict(x))
    assert {a.dtype for a in (*mlp.weights, *mlp.biases, *back.members[0].weights)} == {
        np.dtype(np.float32)
    }


def test_float64_layers_are_kept_in_float32_and_agree_with_float64() -> None:
    rng = np.random.default_rng(5)
    w = (rng.normal(size=(4, 6)), rng.normal(size=(6, 3)))
    b = (rng.normal(size=6), rng.normal(size=3))
    mlp = PointMlp(np.array([1, 2, 3]), np.zeros(4), np.ones(4), w, b)
    assert mlp.weights[0].dtype == np.float32 and mlp.biases[1].dtype == np.float32
    x = rng.normal(size=(50, 4))
    exact = np.maximum(x @ w[0] + b[0], 0.0) @ w[1] + b[1]
    np.testing.assert_allclose(mlp.logits(x), exact, rtol=1e-4, atol=1e-4)


def test_ensemble_averages_its_members_and_round_trips(tmp_path) -> None:
    rng = np.random.default_rng(3)
    x = np.vstack([rng.normal(m, 0.8, (150, 4)) for m in (0, 1, 2)])
    y = np.repeat([1, 2, 3], 150)
    ens = fit_point_ensemble(x, y, members=3, points_per_member=300, seed=7, hidden=(8,))
    assert len(ens.members) == 3 and ens.n_features == 4
    prob = ens.probabilities(x)
    mean = np.mean([m.probabilities(x) for m in ens.members], axis=0)
    np.testing.assert_allclose(prob, mean)  # the members' mean softmax
    np.testing.assert_array_equal(ens.predict(x), ens.classes[prob.argmax(axis=1)])
    a, b = ens.members[0].probabilities(x), ens.members[1].probabilities(x)
    assert not np.allclose(a, b)  # different seeds and subsets: different members
    path = tmp_path / "e.npz"
    ens.save(path, {"members": 3})
    back, meta = PointEnsemble.load(path)
    assert meta == {"members": 3}
    np.testing.assert_allclose(back.probabilities(x), prob)
    with pytest.raises(ValueError, match="differ"):
        PointEnsemble((ens.members[0], fit_point_mlp(x[:, :3], y, hidden=(4,), max_iter=5)))
    with pytest.raises(ValueError, match="at least one member"):
        PointEnsemble(())


def test_numpy_trees_give_scikit_learns_probabilities_and_round_trip(tmp_path) -> None:
    from sklearn.ensemble import HistGradientBoostingClassifier

    rng = np.random.default_rng(4)
    x = np.vstack([rng.normal(m, 0.9, (200, 4)) for m in (0, 1, 2)])
    y = np.repeat([1, 2, 3], 200)
    clf = HistGradientBoostingClassifier(max_iter=15, max_leaf_nodes=7, random_state=0)
    clf.fit(x, y)
    trees = trees_from_sklearn(clf, 4)
    assert trees.n_features == 4 and trees.feature.shape[0] == 15 * 3
    test = rng.normal(1, 1.5, (300, 4))
    np.testing.assert_allclose(trees.probabilities(test), clf.predict_proba(test), atol=1e-12)
    np.testing.assert_array_equal(trees.predict(test), clf.predict(test))
    test[::7, 2] = np.nan  # missing: each node's side (none in training: its larger child)
    np.testing.assert_allclose(trees.probabilities(test), clf.predict_proba(test), atol=1e-12)
    path = tmp_path / "t.npz"
    trees.save(path, {"rounds": 15})
    back, meta = PointTrees.load(path)
    assert meta == {"rounds": 15}
    np.testing.assert_array_equal(back.probabilities(test), trees.probabilities(test))
    np.testing.assert_array_equal(trees.logits(test, chunk=7), trees.logits(test))
    two = HistGradientBoostingClassifier(max_iter=5, random_state=0).fit(x[:400], y[:400])
    binary = trees_from_sklearn(two, 4)  # one logit a round: the second class's
    np.testing.assert_allclose(binary.probabilities(test), two.predict_proba(test), atol=1e-12)
    with pytest.raises(ValueError, match=r"feature indices outside 0\.\.2"):
        dataclasses.replace(trees, n_inputs=3)
    with pytest.raises(ValueError, match="differ in shape"):
        dataclasses.replace(trees, value=trees.value[:, :-1])


def test_the_trees_leaves_are_those_of_a_walk_down_each_tree_alone() -> None:
    """The level-by-level walk, which sets aside the pairs already at a leaf, against the
    plain walk: one row and one tree at a time, node by node to a leaf."""
    rng = np.random.default_rng(11)
    x = rng.normal(0, 1, (1500, 5))
    y = 1 + (x[:, 0] * x[:, 1] > 0) + (np.sin(3 * x[:, 2]) > x[:, 3])
    trees = fit_point_trees(x, y, rounds=6, max_depth=7, seed=3)
    assert trees.depth >= 5  # deep enough for pairs to be set aside more than once
    test = rng.normal(0, 1.3, (57, 5))
    test[::5, 1] = np.nan
    width = trees.feature.shape[1]
    expected = np.empty((len(test), len(trees.feature)), np.int64)
    for r, row in enumerate(test):
        for t in range(len(trees.feature)):
            k = 0
            while trees.left[t, k] != k or trees.right[t, k] != k:
                value = row[trees.feature[t, k]]
                left = (
                    trees.missing_left[t, k]
                    if np.isnan(value)
                    else (value <= trees.threshold[t, k])
                )
                k = trees.left[t, k] if left else trees.right[t, k]
            expected[r, t] = t * width + k
    np.testing.assert_array_equal(trees.leaves(test).reshape(expected.shape), expected)
    np.testing.assert_array_equal(trees.leaves(test[:1]), expected[0])
    assert trees.leaves(test[:0]).shape == (0,) and trees.logits(test[:0]).shape == (0, 3)
    with pytest.raises(ValueError, match="rows of 5 inputs, got shape"):
        trees.leaves(test[:, :4])


def test_fitted_trees_learn_a_sharp_threshold_and_are_deterministic() -> None:
    """What the context model is for: a region boundary at an exact value of a feature."""
    rng = np.random.default_rng(9)
    x = rng.uniform(0, 1, (3000, 3))
    y = np.where(x[:, 0] < 0.333, 1, np.where(x[:, 0] < 0.667, 2, 3))
    a = fit_point_trees(x, y, rounds=20, max_depth=4, seed=1)
    b = fit_point_trees(x, y, rounds=20, max_depth=4, seed=1)
    np.testing.assert_array_equal(a.threshold, b.threshold)
    np.testing.assert_array_equal(a.value, b.value)
    grid = np.column_stack([np.linspace(0, 1, 1001), np.full(1001, 0.5), np.full(1001, 0.5)])
    wrong = a.predict(grid) != np.where(grid[:, 0] < 0.333, 1, np.where(grid[:, 0] < 0.667, 2, 3))
    assert wrong.sum() <= 4  # boundaries placed to within two thousandths


def test_unsure_points_are_the_refiners_doubts_and_lone_pixels() -> None:
    from graspaff_perception.refine import context_features

    v, u = np.mgrid[0:7, 0:7]
    pixels = np.column_stack([v.ravel(), u.ravel()])
    points = np.column_stack([u.ravel() * 0.002, v.ravel() * 0.002, np.zeros(49)])

    def unsure(region_2: list[int]) -> list[int]:
        prob = np.tile([1.0, 0.0, 0.0], (49, 1))
        prob[region_2] = [0.0, 1.0, 0.0]
        prob[0] = [0.995, 0.005, 0.0]  # a corner the refiner doubts
        got = unsure_points(prob, context_features(points, pixels, prob), 0.999)
        return np.flatnonzero(got).tolist()

    assert unsure([24]) == [0, 24]  # the centre pixel, sure of region 2 among region 1
    assert unsure([24, 25]) == [0, 24, 25]  # two side by side: still under half
    block = [16, 17, 18, 23, 24, 25, 30, 31, 32]  # 3×3 of region 2: only its corners (4/9)
    assert unsure(block) == [0, 16, 18, 30, 32]


def test_point_features_follow_the_canonical_frame() -> None:
    # a 10 x 4 x 6 cm box surface sample; canonical frame = identity at the support
    rng = np.random.default_rng(1)
    pts = rng.uniform([-0.05, -0.02, 0.0], [0.05, 0.02, 0.06], (400, 3))
    normals = np.tile([0.0, 0.0, 1.0], (400, 1))
    patch = (pts[:, 0] > 0).astype(np.int64)
    scores = np.array([[1.0, 0.0, -1.0], [-1.0, 0.0, 1.0]])
    x = point_features(Decomposition(pts, normals, patch, np.eye(4)), scores)
    assert x.shape == (400, N_POINT_FEATURES + 3)
    np.testing.assert_allclose(x[:, 3], pts[:, 2] / pts[:, 2].max())  # height fraction
    np.testing.assert_allclose(x[:, 1].min(), 0.0, atol=1e-12)  # along-axis position from 0
    np.testing.assert_allclose(x[:, 1].max(), 1.0)
    np.testing.assert_array_equal(x[:, N_POINT_FEATURES:], scores[patch])  # the patch's scores
    np.testing.assert_allclose(x[:, 5], 1.0)  # normal's up component
    np.testing.assert_allclose(x[:, 2], pts[:, 1] / np.abs(pts[:, 1]).max())  # signed across


def test_point_distances_are_metres_to_the_ends_and_the_top_in_the_canonical_frame() -> None:
    """A 10 x 4 x 6 cm box whose canonical frame is turned 90 degrees about the vertical and
    set on a table 0.7 m up at (0.4, 0.1): the distances are measured in that frame, in
    metres, and stay so whatever the object's size (the fractions do not)."""
    rng = np.random.default_rng(5)
    own = rng.uniform([-0.05, -0.02, 0.0], [0.05, 0.02, 0.06], (300, 3))
    own[:2] = [[-0.05, 0.0, 0.06], [0.05, 0.0, 0.0]]  # the box's ends and top are sampled
    frame = np.eye(4)
    frame[:3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]  # u along world y
    frame[:3, 3] = [0.4, 0.1, 0.7]
    world = own @ frame[:3, :3].T + frame[:3, 3]
    dec = Decomposition(world, np.tile([0.0, 0.0, 1.0], (300, 1)), np.zeros(300, np.int64), frame)
    probe = np.array([[0.4, 0.1 - 0.03, 0.7 + 0.01], [0.4 + 0.01, 0.1 + 0.05, 0.7 + 0.06]])
    got = point_distances(dec, probe)
    assert got.shape == (2, N_POINT_DISTANCES)
    # 2 cm from the -u end, 8 cm from the +u end, 5 cm below the top; then at the +u end's top
    np.testing.assert_allclose(got, [[0.02, 0.08, 0.05], [0.10, 0.0, 0.0]], atol=1e-12)
    twice = frame.copy()  # the same box twice the size: twice the distances, same fractions
    twice[:3, 3] *= 2
    big = Decomposition(world * 2, dec.normals, dec.patch, twice)
    scores = np.zeros((1, 3))
    np.testing.assert_allclose(point_distances(big, world * 2), 2 * point_distances(dec, world))
    np.testing.assert_allclose(
        point_features(big, scores, world * 2)[:, 1], point_features(dec, scores, world)[:, 1]
    )
    ctx = rng.normal(size=(2, 5))
    x = point_features(dec, scores, probe)
    inputs = context_inputs(dec, probe, x, ctx)  # the refiner's, the distances, the context
    np.testing.assert_array_equal(inputs, np.hstack([x, got, ctx]))


def test_full_resolution_points_take_their_nearest_down_sampled_point() -> None:
    rng = np.random.default_rng(2)
    pts = rng.uniform([-0.05, -0.02, 0.0], [0.05, 0.02, 0.06], (300, 3))
    normals = rng.normal(size=(300, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    dec = Decomposition(pts, normals, (pts[:, 2] > 0.03).astype(np.int64), np.eye(4))
    scores = np.array([[1.0, 0.0, -1.0], [-1.0, 0.0, 1.0]])
    own = point_features(dec, scores)
    np.testing.assert_allclose(point_features(dec, scores, pts), own)  # the same points
    near = pts + rng.normal(0, 1e-5, pts.shape)  # full-resolution points beside them
    x = point_features(dec, scores, near)
    np.testing.assert_allclose(x[:, 5:8], own[:, 5:8])  # the normal comes from the neighbour
    np.testing.assert_allclose(x[:, 3], near[:, 2] / pts[:, 2].max())  # its own height
    np.testing.assert_array_equal(x[:, N_POINT_FEATURES:], own[:, N_POINT_FEATURES:])


def test_a_single_perceptron_file_without_members_loads_as_one(tmp_path) -> None:
    rng = np.random.default_rng(4)
    x = rng.normal(size=(90, 3))
    mlp = fit_point_mlp(x, np.repeat([1, 2, 3], 30), hidden=(4,), max_iter=5)
    path = tmp_path / "old.npz"  # the layout of refiner files before ensembles
    np.savez(path, **mlp.arrays(), meta=np.frombuffer(b"{}", dtype=np.uint8))
    back, meta = PointEnsemble.load(path)
    assert len(back.members) == 1 and meta == {}
    np.testing.assert_allclose(back.probabilities(x), mlp.probabilities(x))


def test_context_features_average_the_probabilities_around_each_point() -> None:
    from graspaff_perception.refine import context_features, n_context_features

    # a 7x7 pixel patch of a plane (1 mm apart), region 1 but its centre pixel, region 2
    v, u = np.mgrid[0:7, 0:7]
    pixels = np.column_stack([v.ravel() + 40, u.ravel() + 60])
    points = np.column_stack([u.ravel() * 1e-3, v.ravel() * 1e-3, np.zeros(49)])
    prob = np.tile([1.0, 0.0, 0.0], (49, 1))
    centre, corner = 24, 0
    prob[centre] = [0.0, 1.0, 0.0]
    got = context_features(points, pixels, prob)
    assert got.shape == (49, n_context_features(3)) == (49, 3 * 4 + 4)
    np.testing.assert_allclose(got[:, :3], prob)  # its own
    # 3x3 window: the centre's mean over its 9 pixels, all of them the target's
    np.testing.assert_allclose(got[centre, 3:6], [8 / 9, 1 / 9, 0])
    assert got[centre, 6] == pytest.approx(1.0)
    assert got[corner, 6] == pytest.approx(4 / 9)  # a corner pixel fills 4 of its 9
    np.testing.assert_allclose(got[corner, 3:6], [1, 0, 0])
    # 7x7 window: the centre sees the whole patch, 48 of region 1 and itself
    np.testing.assert_allclose(got[centre, 7:10], [48 / 49, 1 / 49, 0])
    assert got[centre, 10] == pytest.approx(1.0)
    # its 8 nearest points in 3-D are its 8 grid neighbours, all region 1
    np.testing.assert_allclose(got[centre, 11:14], [1, 0, 0])
    assert got[centre + 1, 12] == pytest.approx(1 / 8)  # the centre is one of its neighbour's
    # spacing: 1 mm everywhere on the grid, so the nearest neighbour is the median
    np.testing.assert_allclose(got[:, 14], 1.0)
    # a point seen past an edge, far from the rest, stands out
    far = points.copy()
    far[corner] += [0, 0, 0.02]
    assert context_features(far, pixels, prob)[corner, 14] > 10


def test_context_features_of_one_point_and_of_none() -> None:
    from graspaff_perception.refine import context_features, n_context_features

    one = context_features(np.zeros((1, 3)), np.array([[5, 5]]), np.array([[0.2, 0.3, 0.5]]))
    assert one.shape == (1, n_context_features(3)) and np.isfinite(one).all()
    none = context_features(np.zeros((0, 3)), np.zeros((0, 2), np.int64), np.zeros((0, 3)))
    assert none.shape == (0, n_context_features(3))
