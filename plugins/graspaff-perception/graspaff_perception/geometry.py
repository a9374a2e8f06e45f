"""Point-cloud geometry shared by the stages: planes (PCA, RANSAC), clustering, down-sampling.

Everything is plain numpy/scipy on ``(N, 3)`` float arrays in metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from graspaff.types import FloatArray

IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class Plane:
    """``normal · x = offset``; ``axes`` are the in-plane principal directions (largest first)
    and ``eigenvalues`` the point spread along (axis0, axis1, normal)."""

    normal: FloatArray
    offset: float
    centroid: FloatArray
    axes: FloatArray  # (2, 3)
    eigenvalues: FloatArray  # (3,)

    def distance(self, points: FloatArray) -> FloatArray:
        """Signed distance of every point to the plane (positive on the normal's side)."""
        return points @ self.normal - self.offset


def finite_points(points: FloatArray) -> FloatArray:
    """The rows of ``points`` with three finite coordinates."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return points[np.isfinite(points).all(axis=1)]


def pca_plane(points: FloatArray) -> Plane:
    """The least-squares plane through ``points`` (at least 3)."""
    centroid = points.mean(axis=0)
    cov = np.cov((points - centroid).T) if len(points) > 1 else np.zeros((3, 3))
    eigenvalues, vectors = np.linalg.eigh(cov)  # ascending
    normal = vectors[:, 0]
    axes = np.stack([vectors[:, 2], vectors[:, 1]])
    return Plane(
        normal=normal,
        offset=float(normal @ centroid),
        centroid=centroid,
        axes=axes,
        eigenvalues=eigenvalues[::-1].copy(),
    )


def ransac_plane(
    points: FloatArray,
    threshold: float,
    rng: np.random.Generator,
    iterations: int = 200,
    up: FloatArray | None = None,
    max_tilt_deg: float = 90.0,
) -> tuple[Plane, BoolArray] | None:
    """The plane with the most inliers within ``threshold`` metres, refitted on its inliers by
    PCA.  With ``up`` only planes whose normal is within ``max_tilt_deg`` of it are accepted
    (support planes).  None when fewer than three points or no plane was found."""
    n = len(points)
    if n < 3:
        return None
    idx = rng.integers(0, n, size=(iterations, 3))
    a, b, c = points[idx[:, 0]], points[idx[:, 1]], points[idx[:, 2]]
    normals = np.cross(b - a, c - a)
    norms = np.linalg.norm(normals, axis=1)
    ok = norms > 1e-12
    if not ok.any():
        return None
    normals = normals[ok] / norms[ok, None]
    a = a[ok]
    if up is not None:
        cos = np.abs(normals @ up)
        keep = cos >= np.cos(np.deg2rad(max_tilt_deg)) - 1e-9
        if not keep.any():
            return None
        normals, a = normals[keep], a[keep]
    offsets = np.einsum("ij,ij->i", normals, a)
    # Score candidates in chunks to bound memory: inlier counts per hypothesis.
    sample = points if n <= 4000 else points[rng.choice(n, 4000, replace=False)]
    dist = np.abs(sample @ normals.T - offsets[None, :])
    counts = (dist < threshold).sum(axis=0)
    best = int(np.argmax(counts))
    inliers = np.abs(points @ normals[best] - offsets[best]) < threshold
    if inliers.sum() < 3:
        return None
    plane = pca_plane(points[inliers])
    inliers = np.abs(plane.distance(points)) < threshold
    if up is not None and plane.normal @ up < 0:  # orient support normals upwards
        plane = Plane(-plane.normal, -plane.offset, plane.centroid, plane.axes, plane.eigenvalues)
    return plane, inliers


def voxel_downsample(points: FloatArray, voxel: float) -> IntArray:
    """Indices of one point per occupied voxel of side ``voxel`` (the first met)."""
    if len(points) == 0 or voxel <= 0:
        return np.arange(len(points))
    keys = np.floor((points - points.min(axis=0)) / voxel).astype(np.int64)
    dims = keys.max(axis=0) + 1
    flat = (keys[:, 0] * dims[1] + keys[:, 1]) * dims[2] + keys[:, 2]  # one int per voxel
    _, first = np.unique(flat, return_index=True)
    return np.sort(first)


def euclidean_clusters(points: FloatArray, radius: float, min_size: int = 1) -> list[IntArray]:
    """Connected components of the ``radius``-neighbourhood graph, largest first, each at least
    ``min_size`` points."""
    n = len(points)
    if n == 0:
        return []
    tree = cKDTree(points)
    pairs = tree.query_pairs(radius, output_type="ndarray")
    graph = coo_matrix(
        (np.ones(len(pairs), dtype=np.int8), (pairs[:, 0], pairs[:, 1])), shape=(n, n)
    )
    _, labels = connected_components(graph, directed=False)
    order = np.argsort(labels, kind="stable")  # each component's points in index order
    clusters = np.split(order, np.cumsum(np.bincount(labels))[:-1])
    return sorted((c for c in clusters if len(c) >= min_size), key=len, reverse=True)


def estimate_normals(
    points: FloatArray, k: int = 12, viewpoint: FloatArray | None = None
) -> FloatArray:
    """Per-point normals from the PCA of each point's ``k`` nearest neighbours, turned towards
    ``viewpoint`` when given."""
    n = len(points)
    if n < 3:
        return np.tile(np.array([0.0, 0.0, 1.0]), (n, 1))
    k = min(k, n)
    _, nbrs = cKDTree(points).query(points, k=k)
    local = points[nbrs] - points[nbrs].mean(axis=1, keepdims=True)
    cov = np.einsum("nki,nkj->nij", local, local)
    _, vectors = np.linalg.eigh(cov)
    normals = vectors[:, :, 0]
    if viewpoint is not None:
        flip = np.einsum("ij,ij->i", normals, viewpoint[None, :] - points) < 0
        normals[flip] *= -1
    return normals
