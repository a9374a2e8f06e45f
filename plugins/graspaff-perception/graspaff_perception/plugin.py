"""graspaff-perception's registrations (entry point ``perception`` in group ``graspaff``)."""

from __future__ import annotations

from typing import Any

from graspaff.hookspecs import Register, hookimpl


def _cnn(config: Any) -> Any:
    from graspaff_perception.cnn import CnnPerception  # torch: only when the stage is built

    return CnnPerception(config)


@hookimpl
def register_image_to_labels(register: Register) -> None:
    from graspaff_perception.cnn_config import CnnConfig
    from graspaff_perception.oracle import OracleConfig, OraclePerception

    register("cnn", _cnn, CnnConfig)
    register("oracle", OraclePerception, OracleConfig)


@hookimpl
def register_regions_from_cloud(register: Register) -> None:
    from graspaff_perception.oracle import OracleRegions, OracleRegionsConfig
    from graspaff_perception.patches import Patches, PatchesConfig

    register("patches", Patches, PatchesConfig)
    register("oracle", OracleRegions, OracleRegionsConfig)


@hookimpl
def register_extract_grasp_pose(register: Register) -> None:
    from graspaff_perception.antipodal import Antipodal, AntipodalConfig
    from graspaff_perception.grasp_pose import DominantPlane, DominantPlaneConfig

    register("antipodal", Antipodal, AntipodalConfig)
    register("dominant_plane", DominantPlane, DominantPlaneConfig)


@hookimpl
def register_tasks(register: Register) -> None:
    from graspaff_perception.tasks import (
        EvalPerception,
        EvalPerceptionConfig,
        TrainPerception,
        TrainPerceptionConfig,
    )

    register("train_perception", TrainPerception, TrainPerceptionConfig)
    register("eval_perception", EvalPerception, EvalPerceptionConfig)
