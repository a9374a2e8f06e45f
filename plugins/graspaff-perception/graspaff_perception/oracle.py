"""``perception=oracle``: the simulator's ground-truth attributes, for ablations.

The truth travels with the frame (the core's ``CameraFrame.truth``, filled by the simulator):
``truth["values"]`` maps every attribute to its value; a frame without truth gives a
:class:`NoResult`.
"""

from __future__ import annotations

from dataclasses import dataclass

from graspaff.catalogue import VOCABULARY
from graspaff.types import CameraFrame, Labels, NoResult
from graspaff_perception.frames import frame_truth

STAGE = "imageToLabels"


@dataclass
class OracleConfig:
    full_vector: bool = True  # a score for every vocabulary value (0 for the wrong ones)


class OraclePerception:
    def __init__(self, config: OracleConfig) -> None:
        self.config = config

    def __call__(self, frame: CameraFrame) -> Labels | NoResult:
        truth = frame_truth(frame)
        values = truth.get("values") if truth else None
        if not values:
            return NoResult(STAGE, "no ground truth", "the frame carries no truth['values']")
        if not self.config.full_vector:
            return Labels.certain({str(a): str(v) for a, v in values.items()})
        return Labels(
            {
                a: {v: float(v == values[a]) for v in VOCABULARY[a]}
                for a in VOCABULARY
                if a in values
            }
        )
