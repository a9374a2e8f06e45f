import numpy as np
from graspaff_perception.patches import N_POINT_FEATURES, Decomposition, point_features
from graspaff_perception.refine import PointMlp, fit_point_mlp


def test_numpy_mlp_matches_its_training_and_round_trips(tmp_path) -> None:
    rng = np.random.default_rng(0)
    x = np.vstack([rng.normal(m, 0.4, (150, 5)) for m in (0, 2, 4)])
    y = np.repeat([1, 2, 3], 150)
    mlp = fit_point_mlp(x, y, hidden=(16,), max_iter=200, batch_size=32)
    assert (mlp.predict(x) == y).mean() > 0.97
    path = tmp_path / "r.npz"
    mlp.save(path, {"note": "test"})
    back, meta = PointMlp.load(path)
    assert meta == {"note": "test"}
    np.testing.assert_array_equal(back.predict(x), mlp.predict(x))
    prob = mlp.probabilities(x)
    np.testing.assert_allclose(prob.sum(axis=1), 1.0)
    np.testing.assert_array_equal(mlp.classes[prob.argmax(axis=1)], mlp.predict(x))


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
