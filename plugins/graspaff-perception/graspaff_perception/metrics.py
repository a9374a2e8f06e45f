"""The paper's region metric: Hausdorff distance d_h between predicted and ground-truth region
point sets normalised by object size, and between their 2-D projected rectangles.

Conventions (so that numbers are comparable across runs):

* 3-D: ``d_h = H(P, G) / diag(O)`` with H the symmetric Hausdorff distance between the point
  sets and ``diag(O)`` the diagonal of the axis-aligned bounding box of the object's points.
* 2-D: points are projected into the image (pixels); each set becomes its axis-aligned
  bounding rectangle (filled); ``d_h = H(R_P, R_G) / diag(R_O)`` with the exact Hausdorff
  distance between filled rectangles (for convex sets the supremum is reached at a vertex).
* A region present in the ground truth but not predicted, or predicted but not present, scores
  1.0: the largest value two subsets of the object's box can have.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from scipy.spatial import cKDTree

from graspaff.types import CameraFrame, FloatArray

MISSING = 1.0

#: The paper's shape contexts and the catalogue shapes they cover (elongated objects are
#: cylinders or boxes in the paper's taxonomy; we count them as cylindrical).
SHAPE_CONTEXT: Mapping[str, str] = {
    "cube": "cubic",
    "cylinder": "cylindrical",
    "elongated": "cylindrical",
    "irregular": "irregular",
    "sphere": "spherical",
}
PAPER_HAUSDORFF: Mapping[str, float] = {
    "cubic": 0.01,
    "cylindrical": 0.03,
    "irregular": 0.12,
    "spherical": 0.03,
}


def directed_hausdorff(a: FloatArray, b: FloatArray) -> float:
    """max over a of the distance to the nearest point of b."""
    if len(a) == 0:
        return 0.0
    if len(b) == 0:
        return float("inf")
    d, _ = cKDTree(b).query(a, k=1)
    return float(np.max(d))


def hausdorff(a: FloatArray, b: FloatArray) -> float:
    """Symmetric Hausdorff distance between two point sets (inf if exactly one is empty)."""
    if len(a) == 0 and len(b) == 0:
        return 0.0
    return max(directed_hausdorff(a, b), directed_hausdorff(b, a))


def bbox_diagonal(points: FloatArray) -> float:
    if len(points) == 0:
        return 0.0
    return float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))


def rectangle(points: FloatArray) -> FloatArray:
    """The axis-aligned bounding rectangle ``[[xmin, ymin], [xmax, ymax]]`` of 2-D points."""
    return np.stack([points.min(axis=0), points.max(axis=0)])


def rectangle_hausdorff(r: FloatArray, s: FloatArray) -> float:
    """Exact Hausdorff distance between two filled axis-aligned rectangles."""

    def directed(a: FloatArray, b: FloatArray) -> float:
        corners = np.array([[x, y] for x in a[:, 0] for y in a[:, 1]])
        gap = np.maximum(np.maximum(b[0] - corners, corners - b[1]), 0.0)
        return float(np.max(np.linalg.norm(gap, axis=1)))

    return max(directed(r, s), directed(s, r))


def project_to_image(points: FloatArray, frame: CameraFrame) -> FloatArray:
    """Pixel coordinates (u, v) of world points in ``frame``'s camera."""
    world_to_cam = np.linalg.inv(frame.extrinsics)
    cam = points @ world_to_cam[:3, :3].T + world_to_cam[:3, 3]
    uvw = cam @ frame.intrinsics.T
    return uvw[:, :2] / uvw[:, 2:3]


def region_hausdorff(
    predicted: Mapping[int, FloatArray],
    truth: Mapping[int, FloatArray],
    object_points: FloatArray,
    *,
    min_points: int = 5,
) -> dict[int, float]:
    """Normalised 3-D d_h per region label present in either mapping (with ≥ ``min_points``)."""
    size = bbox_diagonal(object_points)
    labels = {r for r, p in truth.items() if len(p) >= min_points}
    labels |= {r for r, p in predicted.items() if len(p) > 0}
    out = {}
    for r in sorted(labels):
        p = predicted.get(r, np.zeros((0, 3)))
        g = truth.get(r, np.zeros((0, 3)))
        if len(p) == 0 or len(g) < min_points or size <= 0:
            out[r] = MISSING
        else:
            out[r] = min(hausdorff(p, g) / size, MISSING)
    return out


def region_rectangle_hausdorff(
    predicted: Mapping[int, FloatArray],
    truth: Mapping[int, FloatArray],
    object_points: FloatArray,
    *,
    min_points: int = 5,
) -> dict[int, float]:
    """Normalised 2-D d_h between the regions' bounding rectangles (points given in 2-D)."""
    if len(object_points) == 0:
        return {}
    size = float(np.linalg.norm(np.ptp(object_points, axis=0)))
    labels = {r for r, p in truth.items() if len(p) >= min_points}
    labels |= {r for r, p in predicted.items() if len(p) > 0}
    out = {}
    for r in sorted(labels):
        p = predicted.get(r, np.zeros((0, 2)))
        g = truth.get(r, np.zeros((0, 2)))
        if len(p) == 0 or len(g) < min_points or size <= 0:
            out[r] = MISSING
        else:
            out[r] = min(rectangle_hausdorff(rectangle(p), rectangle(g)) / size, MISSING)
    return out
