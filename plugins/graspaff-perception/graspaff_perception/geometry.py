"""Point-cloud geometry shared by the stages: planes (PCA, RANSAC), clustering, down-sampling.

Everything is plain numpy/scipy on ``(N, 3)`` float arrays in metres.  A few helpers
(:func:`row_norms`, :func:`finite_rows`, :func:`percentile`, :func:`column_percentiles`,
:func:`median`) compute what one numpy call does, to the last bit, column by column or from
one partition: for the few thousand points of an object, numpy's reductions over a short last
axis and its percentile's argument handling cost more than the arithmetic.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from graspaff.types import FloatArray

IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]
UP = np.array([0.0, 0.0, 1.0])  # the world's up: gravity's opposite, the support's normal
UP.flags.writeable = False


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

    def flipped(self) -> Plane:
        """The same plane with the opposite normal."""
        return Plane(-self.normal, -self.offset, self.centroid, self.axes, self.eigenvalues)


def percentile(values: FloatArray, q: float | Sequence[float] | FloatArray) -> Any:
    """``np.percentile(values, q)`` (its default, linear method) of a 1-D array: the same
    numbers from one partition, without numpy's argument handling, which costs ten times the
    partition for a patch (a float for a scalar ``q``)."""
    values = np.asarray(values, dtype=np.float64).ravel()
    if len(values) == 0 or np.isnan(values).any():
        return np.percentile(values, q)
    last = len(values) - 1
    at = (np.asarray(q, dtype=np.float64) / 100) * last  # the virtual index, as numpy's
    below = np.floor(at).astype(np.int64)
    above = np.minimum(below + 1, last)
    part = np.partition(values, np.unique(np.concatenate([below.ravel(), above.ravel()])))
    out = _lerp(part[below], part[above], at - below)
    return float(out) if out.ndim == 0 else out


def column_percentiles(values: FloatArray, keep: BoolArray | None, q: FloatArray) -> FloatArray:
    """``np.percentile`` (its default, linear method) of every column of ``values`` over the
    rows it ``keep``s (all rows when None), for all columns at once: ``(len(q), n_columns)``.
    Every column must keep at least one row."""
    if keep is None:
        keep = np.ones(values.shape, bool)
    ordered = np.sort(np.where(keep, values, np.inf), axis=0)
    last = keep.sum(axis=0) - 1
    at = (q / 100)[:, None] * last  # the virtual index, as numpy computes it
    below = np.floor(at).astype(np.int64)
    cols = np.arange(values.shape[1])
    a, b = ordered[below, cols], ordered[np.minimum(below + 1, last), cols]
    return _lerp(a, b, at - below)


def _lerp(a: FloatArray, b: FloatArray, gamma: FloatArray) -> FloatArray:
    """numpy's interpolation between the order statistics ``a`` and ``b`` at ``gamma``: from
    the nearer end, as ``np.percentile`` does (so that the two agree to the last bit)."""
    diff = b - a
    return np.asarray(np.where(gamma >= 0.5, b - diff * (1 - gamma), a + diff * gamma))


def median(values: FloatArray) -> float:
    """``np.median`` of a 1-D array, from one partition (see :func:`percentile`)."""
    values = np.asarray(values, dtype=np.float64).ravel()
    n = len(values)
    if n == 0 or np.isnan(values).any():
        return float(np.median(values))
    half = n // 2
    if n % 2:
        return float(np.partition(values, half)[half])
    part = np.partition(values, [half - 1, half])
    return float((part[half - 1] + part[half]) / 2)


def finite_points(points: FloatArray) -> FloatArray:
    """The rows of ``points`` with three finite coordinates."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return points[finite_rows(points)]


def row_norms(x: FloatArray) -> FloatArray:
    """``np.linalg.norm(x, axis=1)`` for an ``(N, D)`` array with few columns, summed column
    by column (the same sums; numpy reduces a short last axis slowly)."""
    sq = x[:, 0] * x[:, 0]
    for j in range(1, x.shape[1]):
        sq += x[:, j] * x[:, j]
    return np.sqrt(sq)


def finite_rows(points: FloatArray) -> BoolArray:
    """Which rows of an ``(N, 3)`` array have three finite coordinates (column by column:
    numpy reduces a short last axis slowly)."""
    return np.isfinite(points[:, 0]) & np.isfinite(points[:, 1]) & np.isfinite(points[:, 2])


def pca_plane(points: FloatArray) -> Plane:
    """The least-squares plane through ``points`` (at least 3)."""
    centroid = points.mean(axis=0)
    cov = _covariance((points - centroid).T) if len(points) > 1 else np.zeros((3, 3))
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


def _covariance(x: FloatArray) -> FloatArray:
    """``np.cov(x)`` of the rows of ``x`` (``(D, N)``, N > 1): the same operations without its
    argument handling, which costs more than the sums for a patch."""
    x = np.array(x, dtype=np.float64)
    x -= x.mean(axis=1)[:, None]
    c = np.dot(x, x.T)
    c *= np.true_divide(1, x.shape[1] - 1)
    return c


def separating_plane(
    points: FloatArray, side: BoolArray, scale: float = 0.01, c: float = 100.0, steps: int = 25
) -> tuple[FloatArray, float]:
    """The plane that best separates the points with ``side`` true from the others: L2-
    regularised logistic regression (``0.5·|w|² + c·Σ log-loss``, scikit-learn's objective,
    with the points in units of ``scale`` metres about their mean) by Newton's method.
    Returns a unit normal ``n`` and an offset ``d`` with ``points @ n - d`` the signed
    distance in metres, positive on the ``side`` side.  Both sides need points."""
    centre = points.mean(axis=0)
    x = np.column_stack([(points - centre) / scale, np.ones(len(points))])
    y = side.astype(np.float64)
    reg = np.diag([1.0 / c, 1.0 / c, 1.0 / c, 0.0])
    beta = np.zeros(4)
    for _ in range(steps):
        p = 1.0 / (1.0 + np.exp(-np.clip(x @ beta, -30.0, 30.0)))
        grad = x.T @ (p - y) + reg @ beta
        hess = (x * (p * (1.0 - p))[:, None]).T @ x + reg + 1e-9 * np.eye(4)
        step = np.linalg.solve(hess, grad)
        beta -= step
        if np.abs(step).max() < 1e-8:
            break
    w = beta[:3] / scale
    norm = float(np.linalg.norm(w))
    if norm == 0.0:
        return UP.copy(), float(centre[2])
    normal = w / norm
    return normal, float(normal @ centre - beta[3] / norm)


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
    sample = points if n <= 4000 else np.take(points, rng.choice(n, 4000, replace=False), axis=0)
    dist = np.abs(sample @ normals.T - offsets[None, :])
    counts = (dist < threshold).sum(axis=0)
    best = int(np.argmax(counts))
    inliers = np.abs(points @ normals[best] - offsets[best]) < threshold
    if inliers.sum() < 3:
        return None
    plane = pca_plane(np.compress(inliers, points, axis=0))
    inliers = np.abs(plane.distance(points)) < threshold
    if up is not None and plane.normal @ up < 0:  # orient support normals upwards
        plane = plane.flipped()
    return plane, inliers


def voxel_downsample(points: FloatArray, voxel: float) -> IntArray:
    """Indices of one point per occupied voxel of side ``voxel`` (the first met)."""
    return voxel_groups(points, voxel)[0]


def voxel_groups(points: FloatArray, voxel: float) -> tuple[IntArray, IntArray]:
    """:func:`voxel_downsample`'s indices, in increasing order, and every point's voxel: the
    position in those indices of its voxel's first point."""
    if len(points) == 0 or voxel <= 0:
        return np.arange(len(points)), np.arange(len(points))
    keys = np.floor((points - points.min(axis=0)) / voxel).astype(np.int64)
    dims = keys.max(axis=0) + 1
    flat = (keys[:, 0] * dims[1] + keys[:, 1]) * dims[2] + keys[:, 2]  # one int per voxel
    _, first, inverse = np.unique(flat, return_index=True, return_inverse=True)
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return first[order], rank[inverse.ravel()]


def group_boxes(
    group: IntArray, n_groups: int, values: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Per group (index ``group`` of every row of ``values``), the lower and the upper corner
    of its rows' box (infinite for an empty group)."""
    lo = np.full((n_groups, values.shape[1]), np.inf)
    hi = np.full((n_groups, values.shape[1]), -np.inf)
    count = np.bincount(group, minlength=n_groups)
    held = count > 0
    start = (np.cumsum(count) - count)[held]
    ordered = values[np.argsort(group, kind="stable")]
    lo[held] = np.minimum.reduceat(ordered, start, axis=0)
    hi[held] = np.maximum.reduceat(ordered, start, axis=0)
    return lo, hi


def euclidean_clusters(points: FloatArray, radius: float, min_size: int = 1) -> list[IntArray]:
    """Connected components of the ``radius``-neighbourhood graph, largest first, each at least
    ``min_size`` points."""
    if len(points) == 0:
        return []
    labels = cluster_labels(points, radius)
    order = np.argsort(labels, kind="stable")  # each component's points in index order
    clusters = np.split(order, np.cumsum(np.bincount(labels))[:-1])
    return sorted((c for c in clusters if len(c) >= min_size), key=len, reverse=True)


def cluster_labels(points: FloatArray, radius: float) -> IntArray:
    """Every point's connected component of the ``radius``-neighbourhood graph (0, 1, ...)."""
    n = len(points)
    if n == 0:
        return np.zeros(0, np.int64)
    pairs = cKDTree(points).query_pairs(radius, output_type="ndarray")
    # the pairs as a sparse graph, row by row: a stable sort of the first points (a radix sort
    # for 16-bit indices), not scipy's general conversion, which costs more than the search
    first = pairs[:, 0]
    order = np.argsort(first.astype(np.uint16) if n <= 1 << 16 else first, kind="stable")
    indptr = np.zeros(n + 1, np.int64)
    np.cumsum(np.bincount(first, minlength=n), out=indptr[1:])
    graph = csr_matrix((np.ones(len(pairs)), np.take(pairs[:, 1], order), indptr), shape=(n, n))
    # weak components of the one-way edges are the components of the symmetric graph
    _, labels = connected_components(graph, directed=True, connection="weak")
    return np.asarray(labels, np.int64)


def estimate_normals(
    points: FloatArray,
    k: int = 12,
    viewpoint: FloatArray | None = None,
    neighbours: IntArray | None = None,
) -> FloatArray:
    """Per-point normals from the PCA of each point's ``k`` nearest neighbours, turned towards
    ``viewpoint`` when given.  ``neighbours``: each point's nearest points, nearest first
    (itself included), at least ``k`` of them, when they are known already."""
    n = len(points)
    if n < 3:
        return np.tile(UP, (n, 1))
    k = min(k, n)
    if neighbours is None:
        _, nbrs = cKDTree(points).query(points, k=k)
    else:
        nbrs = neighbours[:, :k]
    around = np.take(points, nbrs, axis=0)
    local = around - around.mean(axis=1, keepdims=True)
    cov = np.einsum("nki,nkj->nij", local, local)
    _, vectors = np.linalg.eigh(cov)
    normals = vectors[:, :, 0]
    if viewpoint is not None:
        flip = np.einsum("ij,ij->i", normals, viewpoint[None, :] - points) < 0
        normals[flip] *= -1
    return normals


def orient_edge_on_normals(
    points: FloatArray,
    normals: FloatArray,
    viewpoint: FloatArray,
    max_cos: float = 0.1,
    max_vertical: float = 0.2,
) -> FloatArray:
    """Normals turned towards ``viewpoint`` (as :func:`estimate_normals` gives them), except
    where the surface is seen edge-on: there, a near-horizontal normal points away from the
    vertical axis through the points' mean instead.

    Edge-on: the normal's cosine with the ray to the viewpoint is under ``max_cos`` in
    magnitude; near horizontal: its vertical component is under ``max_vertical``.  A side
    face seen edge-on is still in view, so its true normal faces the viewpoint, but only
    barely: a normal estimated a few degrees off points either way, and the viewpoint test
    flips it at random (on a sponge's long side, a column of pixels got a normal into the
    object).  The object's outside is the better cue there."""
    out = np.array(normals, dtype=np.float64, copy=True)
    if len(points) == 0:
        return out
    ray = viewpoint[None, :] - points
    cos = np.einsum("ij,ij->i", out, ray) / np.maximum(row_norms(ray), 1e-12)
    edge_on = (np.abs(cos) < max_cos) & (np.abs(out[:, 2]) < max_vertical)
    centre = points[:, :2].mean(axis=0)
    radial = np.einsum("ij,ij->i", out[:, :2], points[:, :2] - centre)
    out[edge_on & (radial < 0)] *= -1
    return out
