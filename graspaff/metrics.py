"""The paper's region metric, d_h: the Hausdorff distance between a predicted and a
ground-truth region point set, normalised by the object's size (generic: core code and plugins
use it alike).

Conventions (so that numbers are comparable across runs):

* 3-D: ``d_h = H(P, G) / diag(O)`` with H the symmetric Hausdorff distance between the point
  sets and ``diag(O)`` the diagonal of the axis-aligned bounding box of the object's points.
* 2-D: each point set becomes its axis-aligned bounding rectangle (filled);
  ``d_h = H(R_P, R_G) / diag(R_O)`` with the exact Hausdorff distance between filled rectangles.
* A region is scored when the ground truth shows it by at least ``min_points`` points (5) or
  when it is predicted.  Its score is the distance between the two point sets whenever both
  have points, however few: a region the camera sees by a handful of pixels need not be found,
  but one that is found is compared with those pixels.  A region with points on one side only
  (present but not predicted, or predicted but not present) scores :data:`MISSING` (1.0), the
  largest value two subsets of the object's box can have.  (Counting a true region of under
  ``min_points`` points as absent instead would score finding it 1.0: one pixel more or less
  in the truth would move a view's score by a third.)

The ground truth of a simulated object is its labelled mesh (``mesh_vertices``, ``mesh_faces``,
``face_regions`` in the object frame, ``object_pose`` 4x4): :func:`mesh_region_points` samples a
region's surface in the world frame, keeping only the faces turned towards a viewpoint when one
is given (a camera sees one side of an object; comparing its patch with the whole surface would
measure the far side, not the segmentation).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from scipy.spatial import cKDTree

from graspaff.types import FloatArray

MISSING = 1.0

#: The paper's four shape contexts (Table II) and the catalogue shapes each covers.  The
#: paper's "irregular" objects include its long tools, so elongated shapes count as irregular.
SHAPE_CONTEXT: Mapping[str, str] = {
    "cube": "cubic",
    "cylinder": "cylindrical",
    "sphere": "spherical",
    "irregular": "irregular",
    "elongated": "irregular",
}
SHAPE_CONTEXTS: tuple[str, ...] = ("cubic", "cylindrical", "irregular", "spherical")


def wilson_interval(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a rate ``k / n`` (95 % for the default ``z``); (0, 1) for n = 0."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return float(max(0.0, centre - half)), float(min(1.0, centre + half))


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
    """Diagonal of the axis-aligned bounding box of ``points`` (0 for none)."""
    if len(points) == 0:
        return 0.0
    return float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))


def normalised_hausdorff(predicted: FloatArray, truth: FloatArray, size: float) -> float:
    """``H(predicted, truth) / size`` clipped to :data:`MISSING`; MISSING when either side is
    empty or the size is not positive."""
    if len(predicted) == 0 or len(truth) == 0 or size <= 0:
        return MISSING
    return min(hausdorff(predicted, truth) / size, MISSING)


def scored_labels(
    predicted: Mapping[int, FloatArray], truth: Mapping[int, FloatArray], min_points: int
) -> list[int]:
    """The region labels a view is scored on: those the truth shows by at least
    ``min_points`` points, and those predicted."""
    labels = {r for r, p in truth.items() if len(p) >= min_points}
    return sorted(labels | {r for r, p in predicted.items() if len(p) > 0})


def region_hausdorff(
    predicted: Mapping[int, FloatArray],
    truth: Mapping[int, FloatArray],
    object_points: FloatArray,
    *,
    min_points: int = 5,
) -> dict[int, float]:
    """Normalised 3-D d_h per :func:`scored_labels` label."""
    size = bbox_diagonal(object_points)
    empty = np.zeros((0, 3))
    return {
        r: normalised_hausdorff(predicted.get(r, empty), truth.get(r, empty), size)
        for r in scored_labels(predicted, truth, min_points)
    }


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


def region_rectangle_hausdorff(
    predicted: Mapping[int, FloatArray],
    truth: Mapping[int, FloatArray],
    object_points: FloatArray,
    *,
    min_points: int = 5,
) -> dict[int, float]:
    """Normalised 2-D d_h between the regions' bounding rectangles (points given in 2-D), per
    :func:`scored_labels` label."""
    if len(object_points) == 0:
        return {}
    size = float(np.linalg.norm(np.ptp(object_points, axis=0)))
    out = {}
    for r in scored_labels(predicted, truth, min_points):
        p = predicted.get(r, np.zeros((0, 2)))
        g = truth.get(r, np.zeros((0, 2)))
        if len(p) == 0 or len(g) == 0 or size <= 0:
            out[r] = MISSING
        else:
            out[r] = min(rectangle_hausdorff(rectangle(p), rectangle(g)) / size, MISSING)
    return out


def transform(points: FloatArray, pose: FloatArray) -> FloatArray:
    """``points`` (N, 3) moved by the 4x4 ``pose``."""
    pose = np.asarray(pose, dtype=float)
    return np.asarray(np.asarray(points, dtype=float) @ pose[:3, :3].T + pose[:3, 3], dtype=float)


def mesh_region_points(
    vertices: FloatArray,
    faces: np.ndarray,
    face_regions: np.ndarray,
    region: int,
    pose: FloatArray,
    *,
    n: int = 600,
    rng: np.random.Generator,
    view_from: FloatArray | None = None,
) -> FloatArray:
    """``n`` area-weighted samples (world frame) of the faces labelled ``region`` of a mesh
    given in the object frame and placed by ``pose``.  With ``view_from`` (a world point, the
    camera centre) only faces whose outward normal points towards it are sampled (back faces
    culled; self-occlusion of concave objects is not modelled).  Empty when no face is left."""
    v = transform(vertices, pose)
    tri = v[np.asarray(faces, dtype=int)]  # (F, 3, 3)
    keep = np.asarray(face_regions).reshape(-1) == int(region)
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(normal, axis=1)
    if view_from is not None:
        centre = tri.mean(axis=1)
        keep &= np.einsum("ij,ij->i", normal, np.asarray(view_from, dtype=float) - centre) > 0
    keep &= area > 0
    if not keep.any():
        return np.zeros((0, 3))
    tri, area = tri[keep], area[keep]
    pick = rng.choice(len(tri), size=n, p=area / area.sum())
    a, b = rng.random(n), rng.random(n)
    flip = a + b > 1
    a[flip], b[flip] = 1 - a[flip], 1 - b[flip]
    t = tri[pick]
    return np.asarray(t[:, 0] + a[:, None] * (t[:, 1] - t[:, 0]) + b[:, None] * (t[:, 2] - t[:, 0]))
