"""``perception=oracle`` and ``regions=oracle``: the simulator's ground truth, for ablations.

The truth travels with the frame (the core's ``CameraFrame.truth``, filled by the simulator):
``Truth.values`` maps every attribute to its value and ``Truth.region_mask`` gives the grasp
region (1-3) of every target pixel; a frame without them gives a :class:`NoResult`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspaff.catalogue import VOCABULARY
from graspaff.types import CameraFrame, Labels, NoResult, Regions
from graspaff_perception.frames import check_frame, finite_cloud, frame_truth
from graspaff_perception.patches.cleanup import regions_from_labels
from graspaff_perception.patches.config import SegmentConfig
from graspaff_perception.patches.segment import support_height

STAGE = "imageToLabels"
REGIONS_STAGE = "regionsFromCloud"


@dataclass
class OracleConfig:
    full_vector: bool = True  # a score for every vocabulary value (0 for the wrong ones)


class OraclePerception:
    simulator_truth = ("labels",)

    def __init__(self, config: OracleConfig) -> None:
        self.config = config

    def __call__(self, frame: CameraFrame) -> Labels | NoResult:
        truth = frame_truth(frame)
        values = truth.values if truth else None
        if not values:
            return NoResult(STAGE, "no ground truth", "the frame carries no truth.values")
        if not self.config.full_vector:
            return Labels.certain({str(a): str(v) for a, v in values.items()})
        return Labels(
            {
                a: {v: float(v == values[a]) for v in VOCABULARY[a]}
                for a in VOCABULARY
                if a in values
            }
        )


@dataclass
class OracleRegionsConfig:
    min_points: int = 5  # a region needs this many visible points (what the d_h metric counts
    # as a visible region; regions=patches reports its own from 3)


class OracleRegions:
    """The visible points of each ground-truth region of the target (``regions=oracle``)."""

    simulator_truth = ("regions",)

    def __init__(self, config: OracleRegionsConfig) -> None:
        self.config = config

    def __call__(self, frame: CameraFrame) -> Regions | NoResult:
        return self._regions(frame)

    def _regions(self, frame: CameraFrame) -> Regions | NoResult:
        bad = check_frame(frame, REGIONS_STAGE)
        if bad is not None:
            return bad
        truth = frame_truth(frame)
        mask = truth.region_mask if truth else None
        if mask is None:
            return NoResult(
                REGIONS_STAGE, "no ground truth", "the frame carries no truth.region_mask"
            )
        if np.shape(mask) != np.shape(frame.depth):
            detail = f"truth.region_mask has shape {np.shape(mask)}, depth {frame.depth.shape}"
            return NoResult(REGIONS_STAGE, "no ground truth", detail)
        pts, pix = finite_cloud(frame, np.asarray(mask) > 0)
        labels = np.asarray(mask)[pix[:, 0], pix[:, 1]].astype(np.int64)
        support = support_height(frame, pts, pix, SegmentConfig()) if len(pts) else None
        eye = frame.extrinsics[:3, 3]
        return regions_from_labels(pts, labels, eye, self.config.min_points, support)
