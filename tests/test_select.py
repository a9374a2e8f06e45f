from __future__ import annotations

import numpy as np
import pytest

from graspaff.registry import ConfigError
from graspaff.select import BestConfig, BestRegion
from graspaff.types import GraspAffordance, NoResult, Selection

GA = GraspAffordance(
    affordances=("to_pour", "to_contain"),
    regions=(1, 2, 3),
    p=np.array([[0.1, 0.2, 0.5], [0.6, 0.1, 0.0]]),
    p_affordance=np.array([0.8, 0.7]),
)


def test_requested_affordance_gets_its_best_available_region() -> None:
    select = BestRegion(BestConfig())
    assert select(GA, [1, 2, 3], "to_pour") == Selection("to_pour", 3, 0.5, True)
    assert select(GA, [1, 2], "to_pour") == Selection("to_pour", 2, 0.2, True)


def test_without_request_the_detected_task_then_its_best_region() -> None:
    # to_pour is the likelier task (0.8) though its probability is split over regions
    assert BestRegion(BestConfig())(GA, [1, 2, 3], None) == Selection("to_pour", 3, 0.5, False)
    assert BestRegion(BestConfig())(GA, [1, 2], None) == Selection("to_pour", 2, 0.2, False)


def test_pick_pair_takes_the_most_probable_pair() -> None:
    select = BestRegion(BestConfig(pick="pair"))
    assert select(GA, [1, 2, 3], None) == Selection("to_contain", 1, 0.6, False)


def test_bad_settings_are_refused() -> None:
    with pytest.raises(ConfigError, match=r"select.pick: 'both'; expected one of"):
        BestRegion(BestConfig(pick="both"))
    with pytest.raises(ConfigError, match=r"select.min_probability: 2"):
        BestRegion(BestConfig(min_probability=2))


def test_failures_are_typed_results() -> None:
    select = BestRegion(BestConfig(min_probability=0.9))
    assert isinstance(select(GA, [1, 2, 3], None), NoResult)
    unknown = BestRegion(BestConfig())(GA, [1], "to_fly")
    assert isinstance(unknown, NoResult) and unknown.reason == "unknown_affordance"
    none = BestRegion(BestConfig())(GA, [], None)
    assert isinstance(none, NoResult) and none.reason == "no_region"
