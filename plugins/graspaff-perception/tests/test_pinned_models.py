"""The shipped models' output pinned on synthetic frames: a retrained or changed model file
shows here first (update the pins with the manifest when the models are retrained)."""

import pytest
from graspaff_perception.cnn import CnnPerception
from graspaff_perception.cnn_config import CnnConfig
from graspaff_perception.patches import Patches, PatchesConfig
from graspaff_perception.synthetic import box_scene_frame

from graspaff.types import Labels, Regions

CNN_PIN = {
    "shape": ("cylinder", 0.9812),
    "material": ("aluminium", 0.9853),
    "texture": ("slippery", 0.5045),
    "category": ("crockery", 0.9742),
    "location": ("livingroom", 0.794),
}
REGION_PINS = {
    (0.06, 0.04, 0.08): {1: 105, 2: 75, 3: 18},
    (0.05, 0.05, 0.14): {1: 148, 2: 195, 3: 37},
}


def test_the_shipped_cnn_labels_a_box_frame_as_pinned() -> None:
    labels = CnnPerception(CnnConfig())(box_scene_frame())
    assert isinstance(labels, Labels)
    for attribute, (value, score) in CNN_PIN.items():
        assert labels.best(attribute) == value
        assert labels.scores[attribute][value] == pytest.approx(score, abs=2e-3)


@pytest.mark.parametrize("size", list(REGION_PINS))
def test_the_shipped_region_models_split_a_box_as_pinned(size: tuple[float, float, float]) -> None:
    regions = Patches(PatchesConfig())(box_scene_frame(size=size))
    assert isinstance(regions, Regions)
    assert {r: len(p.points) for r, p in regions.regions.items()} == REGION_PINS[size]
