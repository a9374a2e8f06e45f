"""The ``regions=patches`` stage: segment, decompose, label, clean up."""

from __future__ import annotations

from typing import Any

import numpy as np

from graspaff.registry import ConfigError
from graspaff.types import CameraFrame, NoResult, Regions
from graspaff_perception.frames import check_frame
from graspaff_perception.patches.cleanup import clean_up, regions_from_labels
from graspaff_perception.patches.config import STAGE, PatchesConfig
from graspaff_perception.patches.models import label_points, load_model_sets
from graspaff_perception.patches.segment import segment_target
from graspaff_perception.refine import PointEnsemble, PointTrees
from graspaff_perception.svm import RbfSvm


class Patches:
    """The ``regionsFromCloud`` implementation."""

    def __init__(self, config: PatchesConfig) -> None:
        draws, more_sets = config.models.draws, list(config.models.more_sets)
        if draws < 1:
            raise ConfigError(f"regions.models.draws must be at least 1, got {draws}")
        n_sets = 1 + len(more_sets)
        if draws < n_sets:
            raise ConfigError(
                f"regions.models.draws={draws}: the {n_sets} model sets (the shipped or named "
                f"files and regions.models.more_sets={more_sets}) read a draw each at least; "
                f"set regions.models.draws={n_sets} or more, or regions.models.more_sets=[]"
            )
        self.config = config
        use_mask = config.segment.use_sim_mask
        self.simulator_truth: tuple[str, ...] = ("segmentation",) if use_mask else ()
        # the model sets, and why the stage cannot run (missing or unusable model files; "")
        self.sets, self.model_error = load_model_sets(config.models)

    # the first set's models, for callers that read them (None where missing)
    @property
    def svm(self) -> RbfSvm | None:
        return self.sets[0].svm if self.sets else None

    @property
    def refiner(self) -> PointEnsemble | None:
        return self.sets[0].refiner if self.sets else None

    @property
    def context(self) -> PointTrees | None:
        return self.sets[0].context if self.sets else None

    def __call__(self, frame: CameraFrame) -> Regions | NoResult:
        return self.run(frame)[0]

    def run(self, frame: CameraFrame) -> tuple[Regions | NoResult, dict[str, Any]]:
        """The regions, and the intermediate results (object points, pixels, patches)."""
        info: dict[str, Any] = {}
        bad = check_frame(frame, STAGE)
        if bad is not None:
            return bad, info
        if self.model_error:
            return NoResult(STAGE, "no model", self.model_error), info
        config = self.config
        target = segment_target(frame, config.segment, config.seed)
        if isinstance(target, NoResult):
            return target, info
        info["points"], info["pixels"] = target.points, target.pixels
        eye = frame.extrinsics[:3, 3]
        dec, point_labels, confidence = label_points(self.sets, target, eye, config)
        info["decomposition"] = dec
        point_labels = clean_up(
            target.points,
            target.pixels,
            point_labels,
            confidence,
            np.asarray(frame.depth).shape,
            config.cleanup,
        )
        info["point_labels"] = point_labels
        found = regions_from_labels(
            target.points,
            point_labels,
            eye,
            config.cleanup.min_region_points,
            target.support_z,
        )
        return found, info
