"""The stages on the simulator's own head-camera frames (SAPIEN, CPU), small and seeded."""

import numpy as np
import pytest

pytestmark = pytest.mark.sim


@pytest.fixture(scope="module")
def renderer():
    pytest.importorskip("sapien")
    pytest.importorskip("graspaff_sapien.scenes")
    from graspaff_perception.scene_data import SceneRenderer

    return SceneRenderer(320, 240)


def test_scene_frames_labels_and_stages(renderer) -> None:
    from graspaff_perception.cnn import DEFAULT_WEIGHTS, CnnConfig, CnnPerception
    from graspaff_perception.grasp_pose import DominantPlane, DominantPlaneConfig
    from graspaff_perception.patches import Patches, PatchesConfig
    from graspaff_perception.patches.config import SegmentConfig
    from graspaff_perception.train_regions import view_hausdorff

    from graspaff.types import GripperPose, Labels, NoResult, Regions

    lfs = renderer.render("office", "can", 10_000, np.random.default_rng(0), views=2)
    assert len(lfs) == 2
    lf = lfs[0]
    assert lf.values["location"] == "office" and lf.values["category"] == "crockery"
    frame = lf.frame
    # the jittered second view sees the same instance from a slightly different camera
    assert not np.allclose(lfs[1].frame.extrinsics, frame.extrinsics)
    assert frame.rgb.shape == (240, 320, 3) and frame.rgb.dtype == np.uint8
    target = frame.segmentation == frame.target_id
    assert target.sum() > 200
    assert set(np.unique(lf.region_mask[target])) <= {1, 2, 3}
    for use_mask in (True, False):
        config = PatchesConfig(segment=SegmentConfig(use_sim_mask=use_mask))
        regions, info = Patches(config).run(frame)
        assert isinstance(regions, Regions), regions
        d3, d2 = view_hausdorff(lf, regions, info)  # type: ignore[misc]
        assert 0 <= d3 <= 1 and 0 <= d2 <= 1
    assert isinstance(regions, Regions)
    poses = [DominantPlane(DominantPlaneConfig())(r, frame) for r in regions.regions.values()]
    assert all(isinstance(p, GripperPose | NoResult) for p in poses)
    assert any(isinstance(p, GripperPose) for p in poses)
    if DEFAULT_WEIGHTS.exists():
        labels = CnnPerception(CnnConfig())(frame)
        assert isinstance(labels, Labels)


def test_the_context_model_is_trained_on_what_it_sees_at_run_time(renderer) -> None:
    from graspaff_perception.patches import Patches, PatchesConfig
    from graspaff_perception.patches.config import CleanupConfig, ModelsConfig
    from graspaff_perception.patches.features import N_POINT_DISTANCES, point_distances
    from graspaff_perception.refine import context_features, unsure_points
    from graspaff_perception.train_regions import point_dataset

    lf = renderer.render("kitchen", "mug", 10_001, np.random.default_rng(1), views=1)[0]
    config = PatchesConfig(
        models=ModelsConfig(draws=1, more_sets=[]),
        cleanup=CleanupConfig(clean_components=False, fill_islands=False),
    )
    stage = Patches(config)
    assert stage.svm is not None and stage.refiner is not None and stage.context is not None
    _, info = stage.run(lf.frame)
    n = len(info["points"])
    got = point_dataset(lf, config, stage.svm, n, np.random.default_rng(3), stage.refiner)
    every = point_dataset(lf, config, stage.svm, n, np.random.default_rng(3))  # refiner's rows
    assert got is not None and every is not None
    x, y = got
    assert x.shape[1] == stage.context.n_features and set(np.unique(y)) <= {1, 2, 3}
    # every point, in a seeded order (every target pixel has a region, so none is dropped)
    order = np.random.default_rng(3).choice(n, n, replace=False)
    truth = lf.region_mask[info["pixels"][:, 0], info["pixels"][:, 1]][order]
    assert (truth > 0).all()
    np.testing.assert_array_equal(every[1], truth)
    # the context model's rows: those of the points the refiner was unsure of
    prob = np.empty((n, 3))
    prob[order] = stage.refiner.probabilities(every[0])  # in the run's order
    ctx = context_features(info["points"], info["pixels"], prob)
    unsure = unsure_points(prob, ctx, config.models.context_below)[order]
    assert 0 < unsure.sum() < n
    k = stage.refiner.n_features
    np.testing.assert_array_equal(x[:, :k], every[0][unsure])
    distances = point_distances(info["decomposition"], info["points"][order][unsure])
    np.testing.assert_array_equal(x[:, k : k + N_POINT_DISTANCES], distances)
    # (float32 layers: a batch of other points moves the last digits)
    np.testing.assert_allclose(x[:, k + N_POINT_DISTANCES :], ctx[order][unsure], atol=1e-6)
    np.testing.assert_array_equal(y, truth[unsure])
    # where the run re-read them, its labels are the context model's (no region was lost)
    labels = stage.context.predict(x)
    np.testing.assert_array_equal(labels, info["point_labels"][order[unsure]])
