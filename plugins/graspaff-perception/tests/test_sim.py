"""The stages on frames rendered in SAPIEN (CPU), small and seeded."""

import numpy as np
import pytest

pytestmark = pytest.mark.sim


@pytest.fixture(scope="module")
def studio():
    pytest.importorskip("sapien")
    pytest.importorskip("graspaff_sapien.objects")
    from graspaff_perception.render import Studio

    return Studio(320, 240)


def test_render_labels_and_stages(studio) -> None:
    from graspaff_perception.cnn import DEFAULT_WEIGHTS, CnnConfig, CnnPerception
    from graspaff_perception.grasp_pose import DominantPlane, DominantPlaneConfig
    from graspaff_perception.patches import Patches, PatchesConfig
    from graspaff_perception.train_regions import view_hausdorff

    from graspaff.types import GripperPose, Labels, NoResult, Regions

    lf = studio.render(
        "can", 10_000, np.random.default_rng(0), n_distractors=1, distractor_pool=["ball", "box"]
    )
    frame = lf.frame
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
