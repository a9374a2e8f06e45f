"""The target's points split into patches (Katz & Tal 2003 style, on the point graph).

A k-nearest-neighbour graph whose edge length mixes geodesic and angular distance
``δ·|p-q|/mean + (1-δ)·(1-n_p·n_q)/mean``; k-means gives ``n_seeds`` seeds, every point joins
the seed nearest along the graph (multi-source Dijkstra), and each patch larger than
``max_patch_m`` is split again the same way (binary, level by level) down to ``max_depth``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import numpy.typing as npt
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from graspaff.types import FloatArray
from graspaff_perception.geometry import (
    BoolArray,
    IntArray,
    estimate_normals,
    group_boxes,
    orient_edge_on_normals,
    voxel_downsample,
)
from graspaff_perception.patches.config import DecomposeConfig, FeaturesConfig
from graspaff_perception.patches.features import ShapeContext, object_frame, shape_context


@dataclass(frozen=True)
class Decomposition:
    """The object's (down-sampled) points, their normals and their patch index."""

    points: FloatArray
    normals: FloatArray
    patch: npt.NDArray[np.int64]
    frame: FloatArray  # (4, 4) canonical object frame: columns u, v, up, origin
    extent: BoolArray | None = None  # the points that set the object's extents (None: all)

    @cached_property
    def context(self) -> ShapeContext:
        """The points seen in the canonical frame (computed once, for patch and point
        features alike)."""
        return shape_context(self)


def downsample(points: FloatArray, max_points: int, seed: int = 0) -> FloatArray:
    """At most ``max_points``: a voxel grid sized to hit the budget, then random thinning."""
    if len(points) <= max_points:
        return points
    ext = np.ptp(points, axis=0)
    voxel = float(np.sqrt(np.prod(np.sort(ext)[1:]) / max_points)) if ext.max() > 0 else 0.0
    idx = voxel_downsample(points, voxel * 0.8)
    out = points[idx]
    if len(out) > max_points:
        out = out[np.random.default_rng(seed).choice(len(out), max_points, replace=False)]
    return out


def _sq_dist(a: FloatArray, b: FloatArray) -> FloatArray:
    """Squared distances between the points (last axis) of two broadcastable arrays, summed
    coordinate by coordinate (numpy reduces a short last axis slowly; the sums are the same)."""
    out = (a[..., 0] - b[..., 0]) ** 2
    for j in range(1, a.shape[-1]):
        out += (a[..., j] - b[..., j]) ** 2
    return out


def _first_in_group(group: IntArray, n_groups: int, key: FloatArray) -> IntArray:
    """Per group, the index of the point with the smallest ``key``, the lowest index among
    equal keys (every group non-empty)."""
    low = np.full(n_groups, np.inf)
    np.minimum.at(low, group, key)
    at_low = np.flatnonzero(key == low[group])
    _, first = np.unique(group[at_low], return_index=True)
    return at_low[first]


def _centre_distances(x: FloatArray, centres: FloatArray, group: IntArray) -> FloatArray:
    """Squared distances ``(k, N)`` from every point of ``x`` to each of the ``k`` centres of
    its group (``centres``: ``(n_groups, k, dims)``), summed coordinate by coordinate: the
    sums of ``((x[:, None] - centres[group]) ** 2).sum(-1)``, laid out so that numpy runs
    along the points, not along a short axis."""
    out = np.zeros((centres.shape[1], len(x)))
    for j in range(x.shape[1]):
        out += (x[:, j] - np.take(centres[:, :, j].T, group, axis=1)) ** 2
    return out


def _first_min(d: FloatArray) -> IntArray:
    """``np.argmin(d, axis=0)``, row by row (the first of equal minima)."""
    best, arg = d[0].copy(), np.zeros(d.shape[1], np.int64)
    for j in range(1, len(d)):
        closer = d[j] < best
        best[closer], arg[closer] = d[j, closer], j
    return arg


def _kmeans(
    x: FloatArray,
    group: IntArray,
    n_groups: int,
    k: int,
    rng: np.random.Generator,
    iters: int = 8,
) -> FloatArray:
    """Lloyd's k-means with k-means++ seeding, run in every group of points at once; returns
    the centres, ``(n_groups, k, dims)``.  The first centre is a uniformly drawn point of the
    group, each next one a point drawn with probability proportional to its squared distance
    to the nearest centre so far (the smallest ``Exp(1) / d²``).  A centre that loses all its
    points stays where it was."""
    n, dims = len(x), x.shape[1]
    pick = _first_in_group(group, n_groups, rng.random(n))
    centres = [x[pick]]
    d2 = _sq_dist(x, np.take(x[pick], group, axis=0))
    for _ in range(1, k):
        race = np.where(d2 > 0, rng.exponential(size=n) / np.where(d2 > 0, d2, 1.0), np.inf)
        pick = _first_in_group(group, n_groups, race)
        centres.append(x[pick])
        d2 = np.minimum(d2, _sq_dist(x, np.take(x[pick], group, axis=0)))
    c = np.stack(centres, 1)
    flat = c.reshape(n_groups * k, dims)
    last = None
    for _ in range(iters):
        lab = _first_min(_centre_distances(x, c, group))
        if last is not None and np.array_equal(lab, last):
            break  # converged: the centres would not move again
        last = lab
        cell = group * k + lab
        count = np.bincount(cell, minlength=n_groups * k)
        sums = np.stack([np.bincount(cell, x[:, j], n_groups * k) for j in range(dims)], 1)
        held = count > 0
        flat[held] = sums[held] / count[held, None]
    return c


def _graph(
    points: FloatArray,
    normals: FloatArray,
    k: int,
    delta: float,
    neighbours: tuple[FloatArray, IntArray] | None = None,
) -> csr_matrix:
    """The point graph: each point joined to its ``k`` nearest, weighted by Katz & Tal's mix
    of geodesic and angular distance.  ``neighbours``: the distances and indices of each
    point's nearest points (itself first), at least ``k + 1`` of them, when known already."""
    n = len(points)
    k = min(k + 1, n)
    if neighbours is None:
        dist, nbr = cKDTree(points).query(points, k=k)
    else:
        dist, nbr = neighbours[0][:, :k], neighbours[1][:, :k]
    rows = np.repeat(np.arange(n), k - 1)
    cols = nbr[:, 1:].ravel()
    geo = dist[:, 1:].ravel()
    ang = 1.0 - np.abs(
        np.einsum("ij,ij->i", np.take(normals, rows, axis=0), np.take(normals, cols, axis=0))
    )
    geo_m = geo.mean() if geo.mean() > 0 else 1.0
    ang_m = ang.mean() if ang.mean() > 0 else 1.0
    w = delta * geo / geo_m + (1 - delta) * ang / ang_m + 1e-9
    g = csr_matrix((w, (rows, cols)), shape=(n, n))
    return g.maximum(g.T).tocsr()


def _split(
    patch: IntArray,
    grow: BoolArray,
    k: int,
    points: FloatArray,
    graph: csr_matrix,
    rng: np.random.Generator,
) -> tuple[IntArray, BoolArray]:
    """Split every patch ``p`` with ``grow[p]`` into up to ``k`` patches at once: k-means
    seeds in the patch, then every point joins the seed nearest along the graph's edges inside
    its patch (one multi-source Dijkstra for all of them; a point no seed reaches joins the
    nearest in space).  A patch whose seeds coincide stays whole.  Returns the new patch of
    every point and which patches are new."""
    member = np.flatnonzero(grow[patch])
    group = np.unique(patch[member], return_inverse=True)[1]
    n_groups = int(group.max()) + 1 if len(group) else 0
    x = np.take(points, member, axis=0)
    centres = _kmeans(x, group, n_groups, k, rng)
    near = _centre_distances(x, centres, group)
    seeds = np.stack([_first_in_group(group, n_groups, near[j]) for j in range(k)], 1)
    ordered = np.sort(seeds, axis=1)
    splits = (np.diff(ordered, axis=1) != 0).any(axis=1)
    if not splits.any():
        return patch, np.zeros(int(patch.max()) + 1, bool)
    moved = splits[group]
    rows = np.repeat(np.arange(len(points)), np.diff(graph.indptr))
    inside = patch[rows] == patch[graph.indices]
    indptr = np.concatenate([[0], np.cumsum(np.bincount(rows[inside], minlength=len(points)))])
    sub = csr_matrix((graph.data[inside], graph.indices[inside], indptr), shape=graph.shape)
    sources = np.unique(member[seeds[splits]])
    _, _, owner = dijkstra(
        sub, directed=False, indices=sources, min_only=True, return_predecessors=True
    )
    owner = owner[member].astype(np.int64)
    lost = moved & (owner < 0)
    if lost.any():  # graph components without a seed: nearest seed of the patch in space
        cand = member[seeds[group[lost]]]
        d = _sq_dist(x[lost][:, None], points[cand])
        owner[lost] = cand[np.arange(len(cand)), np.argmin(d, axis=1)]
    label = patch.copy()
    label[member[moved]] = len(points) + owner[moved]
    ids, patch_new = np.unique(label, return_inverse=True)
    return patch_new.astype(np.int64), ids >= len(points)


#: Neighbours (the point included) whose PCA gives a point's normal.
NORMAL_NEIGHBOURS = 12


def decompose(
    points: FloatArray,
    eye: FloatArray,
    config: DecomposeConfig,
    features: FeaturesConfig,
    seed: int = 0,
    support_z: float | None = None,
) -> Decomposition:
    """Hierarchical patch decomposition of an object's points (already down-sampled): the
    object is split into ``n_seeds`` patches, then, level by level, every new patch wider than
    ``max_patch_m`` with at least ``2 * min_patch_points`` points is split in two, until
    ``max_depth`` levels (k-means seeded with ``seed``).  The object's canonical frame comes
    with it (:func:`~graspaff_perception.patches.features.object_frame`, its origin at
    ``support_z``, by default the lowest point's height)."""
    rng = np.random.default_rng(seed)
    n = len(points)
    near = min(max(NORMAL_NEIGHBOURS, config.knn + 1), n)  # one query for normals and graph
    dist, nbr = (a.reshape(n, near) for a in cKDTree(points).query(points, k=near))
    normals = estimate_normals(points, NORMAL_NEIGHBOURS, eye, nbr)
    if config.edge_on_outward:
        normals = orient_edge_on_normals(points, normals, eye)
    graph = _graph(points, normals, config.knn, config.delta, (dist, nbr))
    z0 = float(points[:, 2].min()) if support_z is None else support_z
    frame, extent = object_frame(points, z0, features)
    patch = np.zeros(len(points), np.int64)
    grow = np.array([len(points) > config.n_seeds])
    k = config.n_seeds
    for _ in range(config.max_depth):
        if not grow.any():
            break
        patch, new = _split(patch, grow, k, points, graph, rng)
        lo, hi = group_boxes(patch, len(new), points)
        count = np.bincount(patch, minlength=len(new))
        grow = (
            new
            & (np.linalg.norm(hi - lo, axis=1) > config.max_patch_m)
            & (count >= 2 * config.min_patch_points)
        )
        k = 2
    return Decomposition(points, normals, patch, frame, extent)
