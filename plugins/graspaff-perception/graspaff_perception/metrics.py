"""The paper's region metric as the perception stages report it.

The metric itself (3-D and 2-D-rectangle d_h, shape contexts) is the core's
:mod:`graspaff.metrics`, shared with the robot experiment; this module adds the paper's
published figures and the projection of world points into a camera frame.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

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


def bootstrap_ci(
    values: Sequence[float] | FloatArray,
    rng: np.random.Generator,
    n_boot: int = 2000,
    level: float = 0.95,
) -> tuple[float, float] | None:
    """Percentile bootstrap interval of the mean of ``values`` (views resampled with
    replacement, ``n_boot`` times; ``level`` of the resampled means lie inside); None for
    no values.  A per-context mean d_h is an average over a few dozen views whose spread is
    set by a handful of them, so whether a figure is met is read from this interval, not
    from the mean alone."""
    v = np.asarray(values, dtype=np.float64)
    if v.size == 0:
        return None
    means = v[rng.integers(0, v.size, size=(n_boot, v.size))].mean(axis=1)
    tail = 50.0 * (1.0 - level)
    lo, hi = np.percentile(means, [tail, 100.0 - tail])
    return float(lo), float(hi)


def project_to_image(points: FloatArray, frame: CameraFrame) -> FloatArray:
    """Pixel coordinates (u, v) of world points in ``frame``'s camera."""
    return project(frame, points)


__all__ = [
    "MISSING",
    "PAPER_HAUSDORFF",
    "SHAPE_CONTEXT",
    "bbox_diagonal",
    "bootstrap_ci",
    "directed_hausdorff",
    "hausdorff",
    "project_to_image",
    "rectangle",
    "rectangle_hausdorff",
    "region_hausdorff",
    "region_rectangle_hausdorff",
]
