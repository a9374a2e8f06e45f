"""The paper's region metric as the perception stages report it.

The metric itself (3-D and 2-D-rectangle d_h, shape contexts) is the core's
:mod:`graspaff.metrics`, shared with the robot experiment; this module adds the paper's
published figures and the projection of world points into a camera frame.
"""

from __future__ import annotations

from collections.abc import Mapping

from graspaff.figures import project
from graspaff.metrics import (
    MISSING,
    SHAPE_CONTEXT,
    bbox_diagonal,
    directed_hausdorff,
    hausdorff,
    rectangle,
    rectangle_hausdorff,
    region_hausdorff,
    region_rectangle_hausdorff,
)
from graspaff.types import CameraFrame, FloatArray

#: Mean d_h per shape context reported by Ardón et al. (2019).
PAPER_HAUSDORFF: Mapping[str, float] = {
    "cubic": 0.01,
    "cylindrical": 0.03,
    "irregular": 0.12,
    "spherical": 0.03,
}


def project_to_image(points: FloatArray, frame: CameraFrame) -> FloatArray:
    """Pixel coordinates (u, v) of world points in ``frame``'s camera."""
    return project(frame, points)


__all__ = [
    "MISSING",
    "PAPER_HAUSDORFF",
    "SHAPE_CONTEXT",
    "bbox_diagonal",
    "directed_hausdorff",
    "hausdorff",
    "project_to_image",
    "rectangle",
    "rectangle_hausdorff",
    "region_hausdorff",
    "region_rectangle_hausdorff",
]
