"""The point labels' clean-up, and the regions reported from them.

Small disconnected pieces of a region that the models were unsure of join the region around
them (``clean_components``), and so do islands: small pieces that another region rings in the
image at their own depth (``fill_islands``).  Last (``snap_planes``), the points near each
boundary take the side of the plane that best separates its two regions, where a plane fits
it.  Points with one label form that :class:`Region`; its dominant plane's normal (outward,
towards the camera side) and centroid come along for ``extractGraspPose``.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy import ndimage
from scipy.spatial import cKDTree

from graspaff.types import FloatArray, NoResult, Region, Regions
from graspaff_perception.geometry import euclidean_clusters, pca_plane, separating_plane
from graspaff_perception.patches.config import STAGE, CleanupConfig


def clean_up(
    points: FloatArray,
    pixels: npt.NDArray[np.int64],
    labels: npt.NDArray[np.int64],
    confidence: FloatArray,
    shape: tuple[int, ...],
    config: CleanupConfig,
) -> npt.NDArray[np.int64]:
    """The target's point ``labels`` (``confidence``: the models' probability of each) after
    the clean-ups ``config`` switches on, in turn: a k-NN vote, strays, islands (``pixels``:
    the points' (row, column) in an image of ``shape``), boundary snaps."""
    if config.smooth_k > 1 and len(points) > config.smooth_k:
        _, nb = cKDTree(points).query(points, k=config.smooth_k)
        votes = np.stack([(labels[nb] == r).sum(1) for r in (1, 2, 3)], 1)
        labels = np.argmax(votes, axis=1) + 1
    if config.clean_components:
        labels = clean_components(
            points,
            labels,
            config.component_radius_m,
            config.component_min_share,
            config.component_max_stray,
            confidence,
            config.component_max_confidence,
            config.region_min_share,
            config.region_min_confidence,
            config.component_min_main,
        )
    if config.fill_islands:
        labels = fill_islands(
            points,
            pixels,
            labels,
            shape,
            config.component_radius_m,
            config.island_ring_px,
            config.component_max_stray,
            config.island_far_m,
        )
    if config.snap_planes:
        labels = snap_boundaries(
            points,
            labels,
            config.snap_radius_m,
            config.snap_band_m,
            config.snap_min_agree,
            config.snap_margin_m,
        )
    return labels


def clean_components(
    points: FloatArray,
    labels: npt.NDArray[np.int64],
    radius: float,
    min_share: float = 0.5,
    max_stray: float = 1.0,
    confidence: FloatArray | None = None,
    max_confidence: float = 1.0,
    min_region: float = 0.0,
    min_region_confidence: float = 0.0,
    min_main: int = 0,
) -> npt.NDArray[np.int64]:
    """Relabel strays with the label most common among their neighbours.

    A stray is a small disconnected piece of a region (less than ``min_share`` of that region's
    largest piece and less than ``max_stray`` of all the points) of which the labeller was not
    sure (mean ``confidence`` at most ``max_confidence``: real regions have small separate
    pieces too, seen past an edge or through a gap), or a whole region of less than
    ``min_region`` of the points with a mean confidence under ``min_region_confidence``.
    A region whose largest piece has fewer than ``min_main`` points keeps all its pieces: it
    is specks throughout (a ball's lowest band seen edge-on), not a main piece with strays."""
    labels = labels.copy()
    tree = cKDTree(points)
    conf = np.zeros(len(points)) if confidence is None else confidence

    def relabel(members: npt.NDArray[np.int64], r: int) -> None:
        nb = tree.query_ball_point(points[members], radius * 2)
        others = np.concatenate([labels[np.asarray(n, dtype=np.int64)] for n in nb])
        others = others[others != r]
        if not len(others):  # an isolated piece: its nearest points, however far
            k = min(len(points), len(members) + 8)
            _, near = tree.query(points[members], k=k)
            others = labels[np.asarray(near).ravel()]
            others = others[others != r]
        if len(others):
            labels[members] = np.bincount(others, minlength=4).argmax()

    for r in (1, 2, 3):
        idx = np.flatnonzero(labels == r)
        if len(idx) < 2:
            continue
        if len(idx) < min_region * len(points) and conf[idx].mean() < min_region_confidence:
            relabel(idx, r)
            continue
        comps = euclidean_clusters(points[idx], radius)
        big = len(comps[0])
        if big < min_main:
            continue
        for c in comps[1:]:
            if len(c) >= min_share * big or len(c) >= max_stray * len(points):
                continue
            if conf[idx[c]].mean() <= max_confidence:
                relabel(idx[c], r)
    return labels


def fill_islands(
    points: FloatArray,
    pixels: npt.NDArray[np.int64],
    labels: npt.NDArray[np.int64],
    shape: tuple[int, ...],
    radius: float,
    ring: int = 2,
    max_share: float = 0.05,
    far_m: float = np.inf,
) -> npt.NDArray[np.int64]:
    """Give each island the label most common around it.

    An island is a piece of a region in the image (8-connected pixels of one label, not the
    region's largest piece, under ``max_share`` of the points) whose ring of ``ring`` pixels
    is all target pixels, each within ``2.5 * radius`` of the piece in 3-D.  A true small
    piece of a region is seen past an edge (its ring touches the background or the image's
    border) or through a gap (a depth step); a piece that other surfaces surround at its own
    depth is a mislabel, however sure the labeller was of it.  So is a piece at least two
    pixels wide both ways and more than ``far_m`` from its region's largest piece, even where
    its ring touches the background: a blob on another region's surface across the object
    from its own (a phone's side label on the far corner of its top face), not a face seen
    edge-on (a line a pixel wide, which such pieces at the silhouette are).  It takes the
    label most common in its ring's target pixels, other than its own.  ``pixels`` are the
    points' (row, column) in an image of ``shape``."""
    labels = labels.copy()
    if not len(points):
        return labels
    # work in the target's image box grown by the ring (clipped at the image's border)
    top, left = np.maximum(pixels.min(axis=0) - ring, 0)
    bottom, right = np.minimum(pixels.max(axis=0) + ring + 1, shape[:2])
    h, w = bottom - top, right - left
    rows, cols = pixels[:, 0] - top, pixels[:, 1] - left
    index = np.full((h, w), -1, np.int64)
    index[rows, cols] = np.arange(len(points))
    image = np.zeros((h, w), np.int64)
    image[rows, cols] = labels
    square = np.ones((2 * ring + 1,) * 2, bool)
    block = np.ones((2, 2), bool)
    for r in (1, 2, 3):
        pieces, n = ndimage.label(image == r, structure=np.ones((3, 3), bool))
        if n < 2:
            continue
        sizes = np.bincount(pieces.ravel(), minlength=n + 1)[1:]
        largest = int(np.argmax(sizes)) + 1
        main: cKDTree | None = None  # the largest piece's points, indexed when first needed
        for k, (box_rows, box_cols) in enumerate(ndimage.find_objects(pieces), start=1):
            if k == largest or sizes[k - 1] > max_share * len(points):
                continue
            r0, r1 = box_rows.start - ring, box_rows.stop + ring
            c0, c1 = box_cols.start - ring, box_cols.stop + ring
            if r0 < 0 or c0 < 0 or r1 > h or c1 > w:
                continue  # at the image's border: what lies beyond was not seen
            window = (slice(r0, r1), slice(c0, c1))
            piece = pieces[window] == k
            around = index[window][ndimage.binary_dilation(piece, square) & ~piece]
            members = index[window][piece]
            # a blob (it holds a 2 x 2 block; a line a pixel wide does not) far from the
            # largest piece
            far = bool(np.isfinite(far_m)) and ndimage.binary_erosion(piece, block).any()
            if far:
                if main is None:
                    main = cKDTree(points[index[pieces == largest]])
                far = main.query(points[members])[0].min() > far_m
            if far:
                around = around[around >= 0]
            if not len(around) or (around < 0).any():
                continue  # seen past an edge (or nothing of the target around it)
            gap, _ = cKDTree(points[members]).query(points[around])
            if gap.max() > 2.5 * radius:
                continue  # seen through a gap
            others = labels[around]
            others = others[others != r]
            if len(others):
                new = np.bincount(others, minlength=4).argmax()
                labels[members] = new
                image[window][piece] = new  # later regions see the island filled
    return labels


def snap_boundaries(
    points: FloatArray,
    labels: npt.NDArray[np.int64],
    radius: float,
    band: float,
    min_agree: float = 0.95,
    margin: float = 0.0005,
    min_boundary: int = 8,
) -> npt.NDArray[np.int64]:
    """Put the points near each boundary on the side of the plane that best separates the two
    regions there.

    An object's parts meet along planar cuts (a box's lid, a ball's bands, a knife's blade
    and handle), and a labeller's mistakes there are a jagged line or a blob of one region
    across the cut.  For each pair of regions whose points come within ``radius`` of each
    other at ``min_boundary`` points or more, the plane that best separates their points
    within ``band`` of those places (:func:`separating_plane`) is the cut when it puts at
    least ``min_agree`` of them on their own side; the others, if farther than ``margin``
    from it, take the label of the side they lie on.  A boundary no plane fits so well (a
    plate's rings, a handle's joint seen whole) keeps its labels.  The planes are fitted to
    the labels as they came in, each pair's independently."""
    out = labels.copy()
    if len(points) < 2:
        return out
    pairs = cKDTree(points).query_pairs(radius, output_type="ndarray")
    if not len(pairs):
        return out
    pair_labels = np.sort(labels[pairs], axis=1)  # (lower, higher) label of each pair
    for a, b in ((1, 2), (1, 3), (2, 3)):
        where = np.unique(pairs[(pair_labels[:, 0] == a) & (pair_labels[:, 1] == b)])
        if len(where) < min_boundary:
            continue
        both = np.flatnonzero((labels == a) | (labels == b))
        gap, _ = cKDTree(points[where]).query(points[both], distance_upper_bound=band)
        near = both[np.isfinite(gap)]
        side = labels[near] == a
        normal, offset = separating_plane(points[near], side)
        distance = points[near] @ normal - offset
        if np.mean((distance > 0) == side) < min_agree:
            continue
        move = np.abs(distance) > margin
        out[near[move]] = np.where(distance[move] > 0, a, b)
    return out


def regions_from_labels(
    points: FloatArray,
    labels: npt.NDArray[np.int64],
    eye: FloatArray,
    min_points: int,
    support_z: float | None = None,
) -> Regions | NoResult:
    """One :class:`Region` per label 1-3 with at least ``min_points`` points: its points, its
    PCA plane's centroid and normal (turned towards the camera at ``eye``); the object's
    ``points`` and ``support_z`` go with them."""
    regions: dict[int, Region] = {}
    for r in (1, 2, 3):
        rp = points[labels == r]
        if len(rp) < min_points:
            continue
        plane = pca_plane(rp)
        normal = plane.normal if plane.normal @ (eye - plane.centroid) >= 0 else -plane.normal
        regions[r] = Region(label=r, points=rp, normal=normal, centroid=plane.centroid)
    if not regions:
        return NoResult(STAGE, "no patches", "no region had enough points")
    return Regions(regions, object_points=points, support_z=support_z)
