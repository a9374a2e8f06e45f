import numpy as np
from graspaff_perception.svm import RbfSvm, fit_rbf_svm


def test_numpy_svm_matches_sklearn_and_round_trips(tmp_path) -> None:
    from sklearn.svm import SVC

    rng = np.random.default_rng(0)
    x = np.vstack([rng.normal(m, 0.5, (40, 4)) for m in (0, 2, 4)])
    y = np.repeat([1, 2, 3], 40)
    svm = fit_rbf_svm(x, y, c=3.0)
    z = (x - svm.mean) / svm.scale
    ref = SVC(C=3.0, gamma=svm.gamma, class_weight="balanced").fit(z, (y == 2).astype(int))
    np.testing.assert_allclose(svm.decision(x)[:, 1], ref.decision_function(z), atol=1e-8)
    assert (svm.predict(x) == y).mean() > 0.95
    path = tmp_path / "m.npz"
    svm.save(path, {"note": "test"})
    back, meta = RbfSvm.load(path)
    assert meta == {"note": "test"}
    np.testing.assert_array_equal(back.predict(x), svm.predict(x))
