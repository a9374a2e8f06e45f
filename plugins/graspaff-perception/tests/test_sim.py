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
        regions, info = Patches(PatchesConfig(use_sim_mask=use_mask)).run(frame)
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
