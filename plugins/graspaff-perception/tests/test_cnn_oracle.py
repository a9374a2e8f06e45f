import dataclasses

import numpy as np
import pytest
from graspaff_perception.cnn import (
    CROP,
    DEFAULT_WEIGHTS,
    CnnConfig,
    CnnPerception,
    cloud_segmentation,
    crop_box,
    object_crop,
)
from graspaff_perception.frames import with_truth
from graspaff_perception.oracle import (
    OracleConfig,
    OraclePerception,
    OracleRegions,
    OracleRegionsConfig,
)
from graspaff_perception.patches import PatchesConfig
from graspaff_perception.synthetic import blank_frame, box_scene_frame

from graspaff.catalogue import VOCABULARY
from graspaff.registry import ConfigError
from graspaff.types import Labels, NoResult, Regions, Truth

needs_weights = pytest.mark.skipif(not DEFAULT_WEIGHTS.exists(), reason="no shipped CNN weights")


def test_crop_box_is_square_and_padded() -> None:
    mask = np.zeros((50, 60), bool)
    mask[10:20, 30:50] = True
    x0, y0, x1, y1 = crop_box(mask)  # type: ignore[misc]
    assert x1 - x0 == y1 - y0 and x1 - x0 > 20
    assert object_crop(box_scene_frame()).shape == (CROP, CROP, 3)  # type: ignore[union-attr]


@needs_weights
def test_cnn_scores_every_vocabulary_value() -> None:
    labels = CnnPerception(CnnConfig())(box_scene_frame())
    assert isinstance(labels, Labels)
    for a, values in VOCABULARY.items():
        assert set(labels.scores[a]) == set(values)
        assert sum(labels.scores[a].values()) == pytest.approx(1.0, abs=1e-5)


@needs_weights
def test_cnn_bad_images_give_typed_no_results() -> None:
    stage = CnnPerception(CnnConfig())
    frame = blank_frame()
    for bad in (
        np.zeros((60, 80), np.uint8),
        np.zeros((60, 80, 4), np.uint8),
        np.zeros((60, 80, 3), np.float64),
        np.zeros((2, 2, 3), np.uint8),
    ):
        got = stage(dataclasses.replace(frame, rgb=bad))  # type: ignore[arg-type]
        assert isinstance(got, NoResult) and got.reason == "bad image", got
    got = CnnPerception(CnnConfig(mask_fallback="none"))(frame)
    assert isinstance(got, NoResult) and got.reason == "no object found"


def test_the_crop_without_the_mask_comes_from_the_point_cloud() -> None:
    frame = box_scene_frame()
    v, u = np.mgrid[0 : frame.rgb.shape[0], 0 : frame.rgb.shape[1]]
    rgb = np.stack([u * 255 // u.max(), v * 255 // v.max(), np.zeros_like(u)], -1)
    frame = dataclasses.replace(frame, rgb=rgb.astype(np.uint8))  # where a crop is, it shows
    masked = object_crop(frame)
    assert masked is not None
    unlabelled = dataclasses.replace(frame, segmentation=np.zeros_like(frame.segmentation))
    cloud = object_crop(unlabelled, "cloud", use_sim_mask=False)
    assert cloud is not None
    np.testing.assert_array_equal(cloud, masked)  # the ray-cast box is found whole
    assert object_crop(unlabelled, "none") is None  # the mask is asked for, and is empty
    centre = object_crop(frame, "centre", use_sim_mask=False)
    assert centre is not None and not np.array_equal(centre, masked)
    assert object_crop(frame, "none", use_sim_mask=False) is None
    assert object_crop(blank_frame(), "cloud") is None  # nothing in view


def test_the_cloud_crop_segments_with_the_configured_regions_fields() -> None:
    """``perception.segmentation`` (``${regions}`` in experiment=no_mask) reaches the crop:
    a patches config's fields are used, checked by name and type; another regions
    implementation's config gives the defaults."""
    unlabelled = dataclasses.replace(
        box_scene_frame(), segmentation=np.zeros_like(box_scene_frame().segmentation)
    )
    tight = {"group_gap_m": 0.02, "min_object_points": 10**6}
    got = cloud_segmentation({"name": "patches", "segment": tight})
    assert got.segment.group_gap_m == 0.02 and got.segment.min_object_points == 10**6
    assert object_crop(unlabelled, "cloud", False, got) is None  # the box is too small now
    assert object_crop(unlabelled, "cloud", False, cloud_segmentation({})) is not None
    assert cloud_segmentation({"name": "oracle", "min_points": 5}) == PatchesConfig()
    wrong = r"perception\.segmentation\.segment\.group_gap: .*not in"
    with pytest.raises(ConfigError, match=wrong):
        cloud_segmentation({"name": "patches", "segment": {"group_gap": 0.02}})
    with pytest.raises(ConfigError, match=r"perception\.segmentation\.group_gap_m: .*not in"):
        cloud_segmentation({"name": "patches", "group_gap_m": 0.02})  # a section's key, flat
    many = r"perception\.segmentation\.segment\.min_object_points: .*'many'"
    with pytest.raises(ConfigError, match=many):
        CnnPerception(CnnConfig(segmentation={"segment": {"min_object_points": "many"}}))


def test_cnn_crop_fallback_is_checked_and_reported() -> None:
    with pytest.raises(ConfigError, match=r"perception\.mask_fallback must be one of"):
        CnnPerception(CnnConfig(mask_fallback="middle"))


@needs_weights
def test_cnn_with_nothing_in_the_cloud_is_a_typed_no_result() -> None:
    got = CnnPerception(CnnConfig(use_sim_mask=False, mask_fallback="cloud"))(blank_frame())
    assert isinstance(got, NoResult) and got.reason == "no object found"
    assert "point cloud" in got.detail


def test_cnn_without_weights_is_a_no_result(tmp_path) -> None:
    got = CnnPerception(CnnConfig(weights=str(tmp_path / "x.pt")))(box_scene_frame())
    assert isinstance(got, NoResult) and got.reason == "no model"


def test_oracle_reads_the_frame_truth() -> None:
    values = {
        "shape": "cube",
        "material": "cardboard",
        "texture": "smooth",
        "category": "crockery",
        "location": "kitchen",
    }
    base = box_scene_frame()
    labels = OraclePerception(OracleConfig())(with_truth(base, Truth(values=values)))
    assert isinstance(labels, Labels) and labels.top() == values
    assert set(labels.scores["shape"]) == set(VOCABULARY["shape"])
    missing = OraclePerception(OracleConfig())(base)
    assert isinstance(missing, NoResult) and missing.reason == "no ground truth"
    no_values = OraclePerception(OracleConfig())(with_truth(base, Truth(object="box")))
    assert isinstance(no_values, NoResult) and "truth.values" in no_values.detail


def test_oracle_regions_are_the_truth_masks_points() -> None:
    base = box_scene_frame()
    target = base.segmentation == base.target_id
    world = base.point_cloud()
    z = np.zeros(base.depth.shape)
    z[base.depth > 0] = world[:, 2]
    mask = np.where(target, np.where(z > 0.06, 1, 2), 0).astype(np.int8)  # lid, then the body
    regions = OracleRegions(OracleRegionsConfig())(with_truth(base, Truth(region_mask=mask)))
    assert isinstance(regions, Regions) and set(regions.regions) == {1, 2}
    lid = regions.regions[1]
    assert len(lid.points) == int((mask == 1).sum())
    assert lid.points[:, 2].min() > 0.06 - 1e-9
    assert lid.normal[2] > 0.95  # mostly the top face: its plane faces up, to the camera
    missing = OracleRegions(OracleRegionsConfig())(base)
    assert isinstance(missing, NoResult) and missing.reason == "no ground truth"
    no_mask = OracleRegions(OracleRegionsConfig())(with_truth(base, Truth(object="box")))
    assert isinstance(no_mask, NoResult) and "truth.region_mask" in no_mask.detail
    wrong = OracleRegions(OracleRegionsConfig())(with_truth(base, Truth(region_mask=mask[:5])))
    assert isinstance(wrong, NoResult) and wrong.reason == "no ground truth"
    assert "shape (5, 160)" in wrong.detail


def test_cnn_with_unusable_weights_is_a_no_result(tmp_path) -> None:
    broken = tmp_path / "cnn.pt"
    broken.write_bytes(b"not a state dict")
    got = CnnPerception(CnnConfig(weights=str(broken)))(box_scene_frame())
    assert isinstance(got, NoResult) and got.reason == "no model" and str(broken) in got.detail
