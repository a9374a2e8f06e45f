import dataclasses
from typing import Any

import numpy as np
import pytest
from graspaff_perception.geometry import (
    euclidean_clusters,
    orient_edge_on_normals,
    pca_plane,
    ransac_plane,
    separating_plane,
)
from graspaff_perception.patches import Patches, PatchesConfig
from graspaff_perception.patches.cleanup import clean_components, fill_islands, snap_boundaries
from graspaff_perception.patches.config import (
    CleanupConfig,
    DecomposeConfig,
    FeaturesConfig,
    ModelsConfig,
    SegmentConfig,
)
from graspaff_perception.patches.decompose import Decomposition, _graph, _kmeans, _split, decompose
from graspaff_perception.patches.features import (
    N_FEATURES,
    canonical_frame,
    end_bumps,
    footprint_axes,
    footprint_fill,
    patch_features,
    point_features,
    taller_end,
)
from graspaff_perception.patches.models import draw
from graspaff_perception.patches.segment import (
    join_mixed_pixels,
    mixed_pixels,
    object_groups,
    segment_target,
    support_plane,
)
from graspaff_perception.synthetic import blank_frame, box_scene_frame, boxes_scene_frame

from graspaff.registry import ConfigError
from graspaff.types import NoResult, Regions


def test_ransac_finds_the_support_plane() -> None:
    rng = np.random.default_rng(0)
    table = np.column_stack(
        [rng.uniform(-0.3, 0.3, 2000), rng.uniform(-0.3, 0.3, 2000), rng.normal(0, 0.001, 2000)]
    )
    blob = rng.normal([0, 0, 0.05], 0.02, (300, 3))
    found = ransac_plane(
        np.vstack([table, blob]), 0.005, rng, up=np.array([0, 0, 1.0]), max_tilt_deg=20
    )
    assert found is not None
    plane, inliers = found
    np.testing.assert_allclose(plane.normal, [0, 0, 1], atol=0.01)
    assert inliers[:2000].mean() > 0.99 and inliers[2000:].mean() < 0.2


def test_euclidean_clusters_split_separate_blobs() -> None:
    rng = np.random.default_rng(1)
    a = rng.normal([0, 0, 0], 0.005, (200, 3))
    b = rng.normal([0.2, 0, 0], 0.005, (100, 3))
    clusters = euclidean_clusters(np.vstack([a, b]), 0.03)
    assert [len(c) for c in clusters[:2]] == [200, 100]


def test_pca_plane_of_tilted_patch() -> None:
    rng = np.random.default_rng(2)
    uv = rng.uniform(-1, 1, (200, 2))
    n = np.array([1.0, 1.0, 1.0]) / np.sqrt(3)
    e1 = np.array([1.0, -1.0, 0.0]) / np.sqrt(2)
    e2 = np.cross(n, e1)
    plane = pca_plane(uv[:, :1] * e1 + uv[:, 1:] * 0.3 * e2)
    assert abs(plane.normal @ n) == pytest.approx(1.0, abs=1e-9)
    assert abs(plane.axes[0] @ e1) == pytest.approx(1.0, abs=1e-3)


@pytest.mark.parametrize("use_mask", [True, False])
def test_segmentation_of_a_box_on_a_table(use_mask: bool) -> None:
    frame = box_scene_frame()
    got = segment_target(frame, SegmentConfig(use_sim_mask=use_mask))
    assert not isinstance(got, NoResult), got
    in_mask = frame.segmentation[got.pixels[:, 0], got.pixels[:, 1]] == 7
    assert in_mask.mean() > 0.97
    assert len(got.points) > 0.9 * (frame.segmentation == 7).sum()
    assert got.support_z == pytest.approx(0.0, abs=0.002)


def test_the_support_plane_is_refitted_clear_of_the_objects_bottoms() -> None:
    """A table with 0.5 mm of depth noise and, on one side, the bottom 6 mm of objects (in the
    RANSAC band): the refit leaves them out, and the roughness is the table's noise."""
    rng = np.random.default_rng(3)
    table = np.column_stack(
        [rng.uniform(-0.4, 0.4, 4000), rng.uniform(-0.4, 0.4, 4000), rng.normal(0, 5e-4, 4000)]
    )
    bottoms = np.column_stack(
        [rng.uniform(0.2, 0.4, 1500), rng.uniform(-0.4, 0.4, 1500), rng.uniform(0, 0.006, 1500)]
    )
    found = support_plane(np.vstack([table, bottoms]), SegmentConfig())
    assert found is not None
    plane, roughness = found
    tilt = np.degrees(np.arccos(plane.normal[2]))
    assert tilt < 0.05 and abs(plane.offset) < 2e-4
    assert roughness == pytest.approx(5e-4, rel=0.2)
    # the fit to the RANSAC band (every point here) is tilted by the bottoms
    assert np.degrees(np.arccos(pca_plane(np.vstack([table, bottoms])).normal[2])) > 3 * tilt


def test_segmentation_keeps_a_flat_object_whole() -> None:
    """A 16 x 3 cm plate 5 mm tall (a knife's or a spatula's blade): without the mask, all its
    points above a tenth of a millimetre, not only those above a centimetre's lift."""
    frame = boxes_scene_frame([((-0.08, -0.015, 0), (0.08, 0.015, 0.005), 7)], 240, 320, 280)
    got = segment_target(frame, SegmentConfig(use_sim_mask=False))
    assert not isinstance(got, NoResult), got
    assert (frame.segmentation[got.pixels[:, 0], got.pixels[:, 1]] == 7).all()
    assert len(got.pixels) > 0.98 * (frame.segmentation == 7).sum()


def test_parts_seen_across_a_depth_step_are_one_object() -> None:
    """The target's low front part and its tall back part 3 cm behind it (two clusters, one
    occluding the other in the image) are one object; a box 10 cm to the side is not."""
    frame = boxes_scene_frame(
        [
            ((-0.10, -0.04, 0), (-0.06, 0.04, 0.03), 7),
            ((-0.03, -0.04, 0), (0.01, 0.04, 0.10), 7),
            ((-0.05, 0.14, 0), (0.0, 0.19, 0.06), 8),
        ],
        240,
        320,
        280,
    )
    got = segment_target(frame, SegmentConfig(use_sim_mask=False))
    assert not isinstance(got, NoResult), got
    assert (frame.segmentation[got.pixels[:, 0], got.pixels[:, 1]] == 7).all()
    assert len(got.pixels) > 0.98 * (frame.segmentation == 7).sum()
    apart = segment_target(frame, SegmentConfig(use_sim_mask=False, group_gap_m=0.02))
    assert not isinstance(apart, NoResult)
    assert len(apart.pixels) < 0.8 * (frame.segmentation == 7).sum()


def test_an_object_off_the_support_is_no_target() -> None:
    """Without the mask, a box floating 5 cm above the table (nothing resting on the support)
    is a typed no-result that says why."""
    got = segment_target(box_scene_frame(lift=0.05), SegmentConfig(use_sim_mask=False))
    assert isinstance(got, NoResult) and got.reason == "no object found"
    assert "none on the support" in got.detail


def test_mixed_pixels_are_the_in_between_depths_of_a_step() -> None:
    depth = np.full((6, 8), 1.0)
    depth[:, 4:] = 2.0  # a step between columns 3 and 4
    depth[2:5, 4] = 1.5  # in-between pixels on the far side
    depth[0, 0] = 0.0  # invalid: nobody's neighbour
    got = mixed_pixels(depth, 0.01)
    assert got[2:5, 4].all() and got.sum() == 3
    assert not mixed_pixels(depth, 0.6).any()


def test_a_silhouettes_in_between_pixels_join_the_object() -> None:
    """A row of in-between depths along the box's top edge (the table 15 cm behind it), given
    to the box by the mask as the simulator's are: without the mask they join the box when
    ``mixed_step_m`` is on, and are in no cluster when it is off."""
    frame = box_scene_frame()
    seg = frame.segmentation.copy()
    depth = frame.depth.copy()
    v, u = np.nonzero((seg == 7) & (np.roll(seg, 1, axis=0) == 1))  # the box's top edge
    assert len(v) >= 8 and (depth[v - 2, u] - depth[v, u] > 0.1).all()
    depth[v - 1, u] = (depth[v, u] + depth[v - 2, u]) / 2
    seg[v - 1, u] = 7
    mixed = dataclasses.replace(frame, depth=depth, segmentation=seg)
    row = {(int(a) - 1, int(b)) for a, b in zip(v, u, strict=True)}
    got = segment_target(mixed, SegmentConfig(use_sim_mask=False))
    assert not isinstance(got, NoResult), got
    assert row <= {(int(a), int(b)) for a, b in got.pixels}
    assert (seg[got.pixels[:, 0], got.pixels[:, 1]] == 7).all()
    off = segment_target(mixed, SegmentConfig(use_sim_mask=False, mixed_step_m=0.0))
    assert not isinstance(off, NoResult)
    assert not row & {(int(a), int(b)) for a, b in off.pixels}
    # the join itself: only pixels that touch the chosen ones, through other mixed pixels
    window = np.full((3, 5), 1.0)
    window[:, 3:] = 2.0
    window[:, 2] = 1.5
    pixels = np.argwhere(np.ones((3, 5), bool))
    chosen = pixels[:, 1] < 2
    joined = join_mixed_pixels(window, pixels, chosen, 0.01)
    np.testing.assert_array_equal(joined, pixels[:, 1] < 3)
    far = pixels[:, 1] > 3  # the far side: the mixed column is not reached through them
    np.testing.assert_array_equal(join_mixed_pixels(window, pixels, far, 0.01), far)


def test_object_groups_join_near_touching_clusters_and_split_what_is_too_wide() -> None:
    line = np.linspace(0, 0.1, 11)
    piece = lambda x0, y_px: (  # noqa: E731
        np.column_stack([x0 + line, np.zeros(11), np.zeros(11)]),
        np.column_stack([np.full(11, y_px), np.arange(11)]),
    )
    parts = [piece(0.0, 0), piece(0.13, 1), piece(0.5, 2)]  # 3 cm gap, touching; then far
    points = np.vstack([p for p, _ in parts])
    pixels = np.vstack([q for _, q in parts])
    clusters = [np.arange(11), np.arange(11, 22), np.arange(22, 33)]
    groups = object_groups(points, pixels, clusters, 0.04, 3.0, 0.45)
    assert sorted(len(g) for g in groups) == [11, 22]
    narrow = object_groups(points, pixels, clusters, 0.04, 3.0, 0.2)
    assert sorted(len(g) for g in narrow) == [11, 11, 11]  # joined, 23 cm wide: kept apart


@pytest.mark.parametrize("use_mask", [True, False])
def test_support_height_is_the_table_not_the_lowest_visible_point(use_mask: bool) -> None:
    frame = box_scene_frame(lift=0.02)  # the lowest visible point is 2 cm above the table
    got = segment_target(frame, SegmentConfig(use_sim_mask=use_mask))
    assert not isinstance(got, NoResult), got
    assert got.points[:, 2].min() > 0.019
    assert got.support_z == pytest.approx(0.0, abs=0.002)
    # no table around the target (nothing but the object in view): its lowest point
    alone = dataclasses.replace(frame, depth=np.where(frame.segmentation == 7, frame.depth, 0.0))
    got = segment_target(alone, SegmentConfig(use_sim_mask=True))
    assert not isinstance(got, NoResult)
    assert got.support_z == pytest.approx(got.points[:, 2].min())


def test_the_canonical_frame_follows_a_box_seen_unevenly() -> None:
    """A 20 x 8 cm box footprint turned 30 degrees, its front side seen six times as densely
    (as the head camera sees a box's near face): the frame's axis is the box's side, its origin
    the footprint's centre, where the principal axis of the points would tilt."""
    rng = np.random.default_rng(0)
    a = np.radians(30.0)
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    top = rng.uniform([-0.1, -0.04], [0.1, 0.04], (500, 2))
    front = rng.uniform([-0.1, -0.04], [0.1, -0.03], (3000, 2))
    front[:1500, 0] = rng.uniform(-0.1, -0.02, 1500)  # seen more towards one end
    xy = np.vstack([top, front]) @ rot.T + [0.5, 0.2]
    axis, centre = footprint_axes(xy)
    assert abs(abs(axis @ rot[:, 0]) - 1) < 1e-5
    np.testing.assert_allclose(centre, [0.5, 0.2], atol=2e-3)
    principal = np.linalg.eigh(np.cov(xy.T))[1][:, 1]
    assert np.degrees(np.arccos(abs(principal @ rot[:, 0]))) > 1.0  # the tilt it avoids
    h = 0.02 + 0.01 * (np.vstack([top, front])[:, 0] > 0.05)  # the +x end is taller
    m = canonical_frame(np.column_stack([xy, 0.7 + h]), 0.7)
    np.testing.assert_allclose(m[:2, 0], rot[:, 0], atol=1e-5)  # u towards the taller end
    np.testing.assert_allclose(m[:3, 2], [0, 0, 1])
    np.testing.assert_allclose(m[:3, 3], [0.5, 0.2, 0.7], atol=2e-3)
    for degenerate in (np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]), np.zeros((2, 2))):
        axis, _ = footprint_axes(degenerate)  # a line, too few points: the principal axis
        assert np.isclose(np.linalg.norm(axis), 1.0)


def _block_faces(length: float = 0.10, width: float = 0.07, height: float = 0.035) -> np.ndarray:
    """A block's top face and its +u end face as the head camera samples them (a 2.5 mm grid),
    centred on the origin along u and v, standing on h = 0."""
    s = 0.0025
    along = np.arange(-length / 2, length / 2 + 1e-9, s)
    across = np.arange(-width / 2, width / 2 + 1e-9, s)
    u, v = np.meshgrid(along, across)
    top = np.column_stack([u.ravel(), v.ravel(), np.full(u.size, height)])
    v, h = np.meshgrid(across, np.arange(0, height, s))
    end = np.column_stack([np.full(v.size, length / 2), v.ravel(), h.ravel()])
    return np.vstack([top, end])


def _bump(centre: np.ndarray, axis: int, r: float = 0.003) -> np.ndarray:
    """A half-sphere of radius r on a face whose outward normal is +``axis``."""
    a, b = np.meshgrid(np.linspace(-r, r, 9), np.linspace(-r, r, 9))
    inside = a**2 + b**2 < r**2
    out = np.zeros((int(inside.sum()), 3))
    others = [k for k in range(3) if k != axis]
    out[:, others[0]], out[:, others[1]] = a[inside], b[inside]
    out[:, axis] = np.sqrt(r**2 - a[inside] ** 2 - b[inside] ** 2)
    return out + centre


def test_end_bumps_are_the_points_standing_out_of_a_straight_end() -> None:
    """Two bumps on a block's end face and one on its top at the far end's edge: their points
    more than half a millimetre out of the ends are flagged, nothing else; a block without
    bumps, one whose bumps stand out less than ``min_out``, a round end and a thin object's
    end are left whole."""
    block = _block_faces()
    bumps = np.vstack(
        [
            _bump(np.array([0.05, 0.01, 0.02]), 0),
            _bump(np.array([0.05, -0.025, 0.008]), 0),
            _bump(np.array([-0.0499, 0.0, 0.035]), 2),
        ]
    )
    got = end_bumps(np.vstack([block, bumps]), 0.002)
    assert not got[: len(block)].any()
    standing = np.maximum(bumps[:, 0] - 0.05, -0.05 - bumps[:, 0])
    np.testing.assert_array_equal(got[len(block) :], standing > 0.0005)
    assert got[-len(_bump(np.zeros(3), 2)) :].any()  # the top's bump over the edge too
    assert not end_bumps(block, 0.002).any()
    low = _bump(np.array([0.05, 0.01, 0.02]), 0, r=0.0015)
    assert not end_bumps(np.vstack([block, low]), 0.002).any()
    a = np.linspace(-np.pi / 2, np.pi / 2, 200)  # a round end: a disc's top, to its rim
    r = np.sqrt(np.linspace(0, 1, 20))[:, None] * 0.04
    disc = np.column_stack(
        [(r * np.cos(a)).ravel(), (r * np.sin(a)).ravel(), np.full(r.size * a.size, 0.03)]
    )
    assert not end_bumps(np.vstack([disc, _bump(np.array([0.04, 0.0, 0.02]), 0)]), 0.002).any()
    thin = np.vstack([_block_faces(width=0.012), _bump(np.array([0.05, 0.0, 0.02]), 0)])
    assert not end_bumps(thin, 0.002).any()
    curved = _block_faces()  # a box-like footprint whose +u end bulges 6 mm: not straight
    curved[:, 0] += np.where(curved[:, 0] > 0, 0.0063 - 0.1 + np.sqrt(0.01 - curved[:, 1] ** 2), 0)
    assert footprint_fill(curved[:, :2]) > 0.9
    assert not end_bumps(np.vstack([curved, _bump(np.array([0.056, 0.0, 0.02]), 0)]), 0.002).any()


def test_footprint_fill_tells_a_box_from_round_objects() -> None:
    np.testing.assert_allclose(footprint_fill(_block_faces()[:, :2]), 1.0, atol=1e-9)
    a = np.linspace(0, 2 * np.pi, 400)
    np.testing.assert_allclose(
        footprint_fill(np.column_stack([np.cos(a), np.sin(a)])), np.pi / 4, atol=1e-3
    )
    assert footprint_fill(np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]])) == 0.0


def test_the_extents_leave_the_end_bumps_out() -> None:
    """A 10 cm block with two bumps on an end: its length along u is the block's with
    ``trim_end_bumps`` (the frame refitted without them), the bumps' 10.3 cm without."""
    block = np.vstack(
        [
            _block_faces(),
            _bump(np.array([0.05, 0.01, 0.02]), 0),
            _bump(np.array([0.05, -0.025, 0.008]), 0),
        ]
    )
    eye = np.array([0.5, 0.0, 0.5])
    trimmed = decompose(block, eye, DecomposeConfig(), FeaturesConfig(), support_z=0.0)
    assert trimmed.extent is not None and (~trimmed.extent).sum() > 20
    np.testing.assert_allclose(trimmed.context.ext[0], 0.10, atol=5e-4)
    untrimmed = FeaturesConfig(trim_end_bumps=False)
    whole = decompose(block, eye, DecomposeConfig(), untrimmed, support_z=0.0)
    assert whole.extent is None
    np.testing.assert_allclose(whole.context.ext[0], 0.103, atol=5e-4)


def test_the_taller_end_is_read_from_the_end_tops() -> None:
    """A sponge-like block 10 cm long, its near end (t < -3 cm) 25 % lower; a view that shows
    many low side points towards the far end makes height and position anti-correlated, but
    the far end's top is the taller."""
    rng = np.random.default_rng(3)
    t = rng.uniform(-0.05, 0.05, 2000)
    h = np.where(t < -0.03, 0.03, 0.04)
    side = rng.uniform(0.0, 0.05, 3000)  # low points of the long side, far half only
    t, h = np.concatenate([t, side]), np.concatenate([h, rng.uniform(0.0, 0.01, 3000)])
    assert np.corrcoef(t, h)[0, 1] < 0
    assert taller_end(t, h) == 1
    assert taller_end(-t, h) == -1
    flat = np.full_like(t, 0.02) + 0.001 * t  # equally tall ends: the correlation decides
    assert taller_end(t, flat) == 1 and taller_end(-t, flat) == -1
    assert taller_end(np.zeros(2), np.zeros(2)) == 1  # degenerate: no turn


def _box_top_and_sides() -> tuple[np.ndarray, np.ndarray]:
    """Points 3 mm apart on a 10 x 6 x 4 cm box's top and its two long sides (y = -3 and
    +3 cm), and their true outward normals."""
    xs, ys, zs = (np.arange(-a, a + 1e-9, 0.003) for a in (0.05, 0.03, 0.02))
    top = np.array([(x, y, 0.02) for x in xs for y in ys])
    sides = [np.array([(x, s * 0.03, z) for x in xs for z in zs[:-1]]) for s in (-1, 1)]
    points = np.vstack([top, *sides])
    normals = np.vstack(
        [np.tile([0.0, 0.0, 1.0], (len(top), 1))]
        + [np.tile([0.0, s, 0.0], (len(p), 1)) for s, p in zip((-1.0, 1.0), sides, strict=True)]
    )
    return points, normals


def test_edge_on_normals_point_out_of_the_object() -> None:
    points, truth = _box_top_and_sides()
    # the camera, 1 m away, looks down on the box 2 degrees off the plane of its +y side
    tilt = np.radians(2.0)
    eye = np.array([0.0, 0.03 + np.sin(tilt), 0.02 + np.cos(tilt)])
    rng = np.random.default_rng(0)
    # estimated normals: a degree or so off the truth, and the +y side's of random sign, as the
    # viewpoint test leaves them on a side seen edge-on
    noisy = truth + rng.normal(0.0, 0.01, truth.shape)
    noisy /= np.linalg.norm(noisy, axis=1, keepdims=True)
    side = np.flatnonzero(truth[:, 1] > 0.5)
    noisy[side[rng.random(len(side)) < 0.5]] *= -1
    out = orient_edge_on_normals(points, noisy, eye)
    assert (np.einsum("ij,ij->i", out[side], truth[side]) > 0).all()
    rest = np.setdiff1d(np.arange(len(points)), side)
    np.testing.assert_array_equal(out[rest], noisy[rest])  # seen face-on: as they were
    np.testing.assert_array_equal(np.abs(out), np.abs(noisy))  # only signs change


def test_edge_on_rule_leaves_inner_walls_seen_well_and_vertical_normals() -> None:
    eye = np.array([-1.0, 0.0, 0.5])
    points = np.array([[0.04, 0.0, 0.05], [0.0, 0.0, 0.5], [0.0, 0.04, 0.05]])
    normals = np.array(
        [
            [-1.0, 0.0, 0.0],  # a mug's far inner wall, facing its axis and the camera
            [0.0, 0.0, 1.0],  # vertical, seen edge-on: the rule does not apply
            [0.0, -1.0, 0.0],  # horizontal, edge-on, into the object: turned out
        ]
    )
    out = orient_edge_on_normals(points, normals, eye)
    np.testing.assert_array_equal(out[:2], normals[:2])
    np.testing.assert_array_equal(out[2], [0.0, 1.0, 0.0])
    assert orient_edge_on_normals(np.zeros((0, 3)), np.zeros((0, 3)), eye).shape == (0, 3)


def test_decomposition_covers_every_point_with_small_patches() -> None:
    frame = box_scene_frame()
    pts = segment_target(frame, SegmentConfig()).points  # type: ignore[union-attr]
    dec = decompose(pts, frame.extrinsics[:3, 3], DecomposeConfig(), FeaturesConfig())
    assert dec.patch.shape == (len(pts),)
    sizes = np.bincount(dec.patch)
    assert sizes.min() > 0 and len(sizes) >= 4
    feats = patch_features(dec)
    assert feats.shape == (len(sizes), N_FEATURES) and np.isfinite(feats).all()


def test_kmeans_plus_plus_seeds_every_group_with_the_exact_probabilities() -> None:
    # With no Lloyd step the centres are the seeds: the first uniform in its group, the
    # second drawn with probability proportional to its squared distance to the first.
    x = np.array([[0.0, 0, 0], [1, 0, 0], [3, 0, 0], [0, 0, 0], [0, 2, 0]])
    group = np.array([0, 0, 0, 1, 1])
    rng = np.random.default_rng(11)
    n = 6000
    pairs: dict[tuple[float, float], int] = {}
    for _ in range(n):
        c = _kmeans(x, group, 2, 2, rng, iters=0)
        assert c.shape == (2, 2, 3)
        assert {tuple(c[1, 0]), tuple(c[1, 1])} == {(0.0, 0.0, 0.0), (0.0, 2.0, 0.0)}
        key = (float(c[0, 0, 0]), float(c[0, 1, 0]))
        pairs[key] = pairs.get(key, 0) + 1
    line = [0.0, 1.0, 3.0]
    for a in line:
        d2 = np.array([(a - b) ** 2 for b in line])
        for j, b in enumerate(line):
            p = d2[j] / d2.sum() / 3
            got = pairs.get((a, b), 0) / n
            assert abs(got - p) <= 4 * np.sqrt(p * (1 - p) / n) + 1e-12, (a, b, got, p)


def test_kmeans_finds_the_blobs_of_every_group() -> None:
    rng = np.random.default_rng(2)
    blobs = [(0.0, 0.0), (1.0, 0.0), (5.0, 5.0), (5.0, 7.0)]
    x = np.vstack([rng.normal([bx, by, 0.0], 0.05, (40, 3)) for bx, by in blobs])
    group = np.repeat([0, 1], 80)
    c = _kmeans(x, group, 2, 2, rng)
    for g, (a, b) in enumerate((blobs[:2], blobs[2:])):
        got = sorted(map(tuple, np.round(c[g, :, :2], 1)))
        assert got == sorted([a, b])


def test_split_cuts_only_the_growing_patches_along_the_graph() -> None:
    rng = np.random.default_rng(4)
    left = rng.uniform([0, 0, 0], [0.02, 0.02, 0.001], (30, 3))
    right = left + np.array([0.5, 0, 0])  # far: no k-NN edge joins the two blobs
    still = left + np.array([0, 0.5, 0])
    pts = np.vstack([left, right, still])
    normals = np.tile([0.0, 0.0, 1.0], (len(pts), 1))
    graph = _graph(pts, normals, 6, 0.5)
    patch = np.repeat([0, 1], [60, 30])
    new_patch, new = _split(patch, np.array([True, False]), 2, pts, graph, rng)
    assert len(new) == 3 and new.sum() == 2
    assert len(set(new_patch[:30])) == 1 and len(set(new_patch[30:60])) == 1
    assert new_patch[0] != new_patch[30]
    assert set(new_patch[60:]) == {int(np.flatnonzero(~new)[0])}
    # three blobs, two seeds: the blob no seed reaches joins the seed nearest in space
    three = np.vstack([left + np.array([dx, 0, 0]) for dx in (0.0, 1.0, 1.3)])
    flat = np.tile([0.0, 0.0, 1.0], (90, 1))
    parts, new = _split(
        np.zeros(90, np.int64), np.array([True]), 2, three, _graph(three, flat, 6, 0.5), rng
    )
    assert new.all() and len(set(parts[:30])) == 1 and len(set(parts[30:])) == 1
    assert parts[0] != parts[30]
    # points that all coincide give one seed: the patch stays whole and is not new
    same = np.zeros((10, 3))
    one, fresh = _split(
        np.zeros(10, np.int64),
        np.array([True]),
        2,
        same,
        _graph(same + rng.normal(0, 1e-3, (10, 3)), np.tile([0.0, 0, 1], (10, 1)), 4, 0.5),
        rng,
    )
    assert (one == 0).all() and not fresh.any()


def test_patch_features_of_two_known_patches() -> None:
    square = [[0, 0, 0.01], [0.02, 0, 0.01], [0, 0.02, 0.01], [0.02, 0.02, 0.01]]
    post = [[0.1, 0, 0], [0.1, 0, 0.05]]  # two points: too few for a spread
    pts = np.array(square + post)
    normals = np.array([[0.0, 0, 1]] * 4 + [[1.0, 0, 0]] * 2)
    dec = Decomposition(pts, normals, np.array([0, 0, 0, 0, 1, 1]), np.eye(4))
    f = patch_features(dec)
    ext = np.array([0.1, 0.02, 0.05])  # the object's box; half-widths 0.1 and 0.02
    diag = np.linalg.norm(ext)
    spread = np.sqrt(4 * 0.01**2 / 3) / diag  # the square's variance along u and v (n - 1)
    np.testing.assert_allclose(
        f[0, :15],
        [
            0.1,
            0.5,
            0.2,
            np.hypot(0.01, 0.01) / 0.1,
            1,
            0,
            0,
            0,
            spread,
            spread,
            0,
            0,
            0,
            0.2,
            4 / 6,
        ],
        atol=1e-12,
    )
    np.testing.assert_allclose(
        f[1, :15], [1, 0, 0.5, 1, 0, 1, 0, 1, 0, 0, 0, 0, 1, 0, 2 / 6], atol=1e-12
    )
    np.testing.assert_allclose(f[:, 17:22], [[*ext, 0.5, 0.2]] * 2)
    np.testing.assert_allclose(f[:, 22:], [[0.2, 0.2], [0, 1]], atol=1e-12)


def test_clean_components_relabels_strays() -> None:
    rng = np.random.default_rng(3)
    pts = np.vstack(
        [
            rng.uniform(0, 0.05, (300, 3)) * [1, 1, 0.1],
            rng.uniform(0, 0.05, (300, 3)) * [1, 1, 0.1] + [0.06, 0, 0],
        ]
    )
    labels = np.array([1] * 300 + [2] * 300)
    labels[310:315] = 1  # a stray piece of region 1 inside region 2... adjacent points
    far = np.flatnonzero(np.linalg.norm(pts - [0.09, 0.025, 0.0], axis=1) < 0.004)
    labels[far] = 1
    cleaned = clean_components(pts, labels, 0.003)
    assert (cleaned[far] == 2).all()
    assert (cleaned[:300] == 1).all()


def test_patches_stage_on_a_synthetic_box() -> None:
    out = Patches(PatchesConfig())(box_scene_frame())
    assert isinstance(out, Regions)
    for r, region in out.regions.items():
        assert r in (1, 2, 3) and len(region.points) >= PatchesConfig().cleanup.min_region_points
        assert region.normal is not None and abs(np.linalg.norm(region.normal) - 1) < 1e-9


def test_bad_inputs_give_typed_no_results() -> None:
    stage = Patches(PatchesConfig(segment=SegmentConfig(use_sim_mask=False)))
    empty = stage(blank_frame())
    assert isinstance(empty, NoResult) and empty.reason == "empty cloud"
    frame = blank_frame()
    nan = dataclasses.replace(frame, depth=np.full(frame.depth.shape, np.nan))
    assert isinstance(stage(nan), NoResult)
    wrong = dataclasses.replace(frame, rgb=np.zeros((60, 80), np.uint8))
    got = stage(wrong)
    assert isinstance(got, NoResult) and got.reason == "bad image"
    wrong_dtype = dataclasses.replace(frame, rgb=np.zeros((60, 80, 3), np.float32))
    got = stage(wrong_dtype)
    assert isinstance(got, NoResult) and got.reason == "bad image"
    masked = Patches(PatchesConfig(segment=SegmentConfig(use_sim_mask=True)))(frame)  # target_id 0
    assert isinstance(masked, NoResult) and masked.reason == "no object found"
    assert isinstance(stage("not a frame"), NoResult)  # type: ignore[arg-type]
    # a table and nothing on it
    table_only = box_scene_frame(size=(0.0005, 0.0005, 0.0005))
    got = stage(table_only)
    assert isinstance(got, NoResult) and got.reason == "no object found"


def test_missing_model_is_a_no_result(tmp_path) -> None:
    missing = ModelsConfig(model=str(tmp_path / "none.npz"))
    got = Patches(PatchesConfig(models=missing))(box_scene_frame())
    assert isinstance(got, NoResult) and got.reason == "no model"


def test_clean_components_keeps_pieces_too_big_to_be_strays() -> None:
    # a vessel seen from above: the body's outer wall and, across the rim, its inner wall
    rng = np.random.default_rng(4)
    outer = rng.uniform(0, 0.05, (400, 3)) * [1, 1, 0.1]
    rim = rng.uniform(0, 0.05, (200, 3)) * [1, 1, 0.1] + [0.052, 0, 0]
    inner = rng.uniform(0, 0.05, (100, 3)) * [1, 1, 0.1] + [0.104, 0, 0]
    pts = np.vstack([outer, rim, inner])
    labels = np.array([2] * 400 + [1] * 200 + [2] * 100)
    strict = clean_components(pts, labels, 0.01)  # 100 < half of 400: relabelled
    assert (strict[600:] == 1).all()
    kept = clean_components(pts, labels, 0.01, max_stray=0.05)  # 100 of 700 is no stray
    assert (kept == labels).all()


def test_refiner_is_optional_and_a_missing_one_is_a_no_result(tmp_path) -> None:
    plain = Patches(PatchesConfig(models=ModelsConfig(refine=False)))(box_scene_frame())
    assert isinstance(plain, Regions)
    missing = ModelsConfig(refiner=str(tmp_path / "none.npz"))
    got = Patches(PatchesConfig(models=missing))(box_scene_frame())
    assert isinstance(got, NoResult) and got.reason == "no model" and "refiner" in got.detail


def test_unusable_model_files_are_named_in_the_no_result(tmp_path) -> None:
    from graspaff_perception.refine import PointEnsemble, fit_point_mlp

    broken = tmp_path / "broken.npz"
    broken.write_bytes(b"not a zip archive")
    got = Patches(PatchesConfig(models=ModelsConfig(refiner=str(broken))))(box_scene_frame())
    assert isinstance(got, NoResult) and got.reason == "no model" and str(broken) in got.detail
    rng = np.random.default_rng(0)
    other = tmp_path / "other.npz"  # a refiner fitted on 4 features: the SVM gives 19
    small = fit_point_mlp(rng.normal(size=(60, 4)), np.repeat([1, 2, 3], 20), (4,), max_iter=5)
    PointEnsemble((small,)).save(other)
    got = Patches(PatchesConfig(models=ModelsConfig(refiner=str(other))))(box_scene_frame())
    assert isinstance(got, NoResult) and "takes 4 features, expected 19" in got.detail


def test_context_model_is_optional_and_an_unusable_one_is_named(tmp_path) -> None:
    from graspaff_perception.refine import PointEnsemble, fit_point_mlp, fit_point_trees

    plain = Patches(PatchesConfig(models=ModelsConfig(context=False)))
    assert plain.context is None and isinstance(plain(box_scene_frame()), Regions)
    missing = ModelsConfig(context_model=str(tmp_path / "none.npz"))
    got = Patches(PatchesConfig(models=missing))(box_scene_frame())
    assert isinstance(got, NoResult) and got.reason == "no model"
    assert "context model" in got.detail and "regions.models.context=false" in got.detail
    rng = np.random.default_rng(0)
    other = tmp_path / "other.npz"  # fitted on the refiner's 19 inputs only: 38 expected
    fit_point_trees(rng.normal(size=(60, 19)), np.repeat([1, 2, 3], 20), rounds=2).save(other)
    got = Patches(PatchesConfig(models=ModelsConfig(context_model=str(other))))(box_scene_frame())
    assert isinstance(got, NoResult) and "takes 19 features, expected 38" in got.detail
    two = tmp_path / "two.npz"  # the right width, but regions 1 and 2 only
    fit_point_trees(rng.normal(size=(60, 38)), np.repeat([1, 2], 30), rounds=2).save(two)
    got = Patches(PatchesConfig(models=ModelsConfig(context_model=str(two))))(box_scene_frame())
    assert isinstance(got, NoResult) and got.reason == "no model"
    assert "gives regions [1, 2], the refiner [1, 2, 3]" in got.detail
    mlp = tmp_path / "mlp.npz"  # a perceptron file where trees are expected
    small = fit_point_mlp(rng.normal(size=(60, 38)), np.repeat([1, 2, 3], 20), (4,), max_iter=5)
    PointEnsemble((small,)).save(mlp)
    got = Patches(PatchesConfig(models=ModelsConfig(context_model=str(mlp))))(box_scene_frame())
    assert isinstance(got, NoResult) and "unreadable region context model" in got.detail
    assert "holds no trees" in got.detail


def test_the_context_model_reads_only_the_points_the_refiner_was_unsure_of() -> None:
    frame = box_scene_frame()
    one = ModelsConfig(draws=1, more_sets=[])  # the draws' mean probabilities are less sure
    refiner_only = PatchesConfig(models=dataclasses.replace(one, context=False))
    none_unsure = PatchesConfig(models=dataclasses.replace(one, context_below=0.0))
    np.testing.assert_array_equal(
        Patches(none_unsure).run(frame)[1]["point_labels"],
        Patches(refiner_only).run(frame)[1]["point_labels"],
    )
    impl = Patches(PatchesConfig(models=ModelsConfig(context_below=1.01)))  # every point re-read
    seen: list[int] = []
    assert len(impl.sets) == 2
    for models in impl.sets:
        assert models.context is not None

        def spy(x: np.ndarray, read: Any = models.context.probabilities) -> np.ndarray:
            seen.append(len(x))
            return read(x)  # type: ignore[no-any-return]

        object.__setattr__(models.context, "probabilities", spy)
    info = impl.run(frame)[1]
    assert seen == [len(info["points"])] * impl.config.models.draws  # once a draw, by its set


def test_draws_average_the_refiners_probabilities_dealt_to_the_model_sets_in_turn() -> None:
    frame = box_scene_frame()
    config = PatchesConfig(
        decompose=DecomposeConfig(max_points=60),  # the box shows 198 points: each draw keeps
        # other ones
        models=ModelsConfig(draws=3, context=False),
        cleanup=CleanupConfig(clean_components=False, fill_islands=False, snap_planes=False),
    )
    stage = Patches(config)
    assert [m.svm for m in stage.sets] == [stage.svm, stage.sets[1].svm]
    assert stage.sets[0].svm is not stage.sets[1].svm  # the shipped second set
    target = segment_target(frame, config.segment)
    assert not isinstance(target, NoResult)
    assert len(target.points) > 2 * config.decompose.max_points
    eye = frame.extrinsics[:3, 3]
    draws = [draw(target, eye, config, seed) for seed in (0, 1, 2)]
    assert not np.array_equal(draws[0][0].points, draws[1][0].points)
    readers = [stage.sets[0], stage.sets[1], stage.sets[0]]  # draw k: set k mod 2
    prob = []
    for models, (dec, near) in zip(readers, draws, strict=True):
        assert models.refiner is not None
        scores = models.svm.decision(patch_features(dec))
        prob.append(models.refiner.probabilities(point_features(dec, scores, target.points, near)))
    info = stage.run(frame)[1]
    mean = (prob[0] + prob[1] + prob[2]) / 3
    classes = readers[0].refiner.classes  # type: ignore[union-attr]
    np.testing.assert_array_equal(info["point_labels"], classes[mean.argmax(1)])
    np.testing.assert_array_equal(info["decomposition"].points, draws[0][0].points)

    def drawn(n: int, **more: Any) -> PatchesConfig:
        models = dataclasses.replace(config.models, draws=n, **more)
        return dataclasses.replace(config, models=models)

    one = Patches(drawn(1, more_sets=[])).run(frame)[1]["point_labels"]
    np.testing.assert_array_equal(one, classes[prob[0].argmax(1)])
    with pytest.raises(ConfigError, match=r"regions\.models\.draws must be at least 1, got 0"):
        Patches(drawn(0))
    with pytest.raises(ConfigError, match=r"models\.draws=1: the 2 model sets .* read a draw"):
        Patches(drawn(1))


def test_a_missing_or_mismatched_model_set_is_named_in_the_no_result(tmp_path) -> None:
    from graspaff_perception.patches.models import MODEL_DIR, SET_FILES, set_folder
    from graspaff_perception.svm import RbfSvm

    assert set_folder("regions_seed1000") == MODEL_DIR / "regions_seed1000"
    assert set_folder(str(tmp_path)) == tmp_path
    nowhere = ModelsConfig(more_sets=[str(tmp_path / "nowhere")])
    got = Patches(PatchesConfig(models=nowhere))(box_scene_frame())
    assert isinstance(got, NoResult) and got.reason == "no model"
    assert "regions.models.more_sets entry" in got.detail and "nowhere" in got.detail
    svm, meta = RbfSvm.load(MODEL_DIR / SET_FILES[0])
    two = dataclasses.replace(svm, classes=svm.classes[::-1].copy())  # regions listed otherwise
    two.save(tmp_path / SET_FILES[0], meta)
    for name in SET_FILES[1:]:
        (tmp_path / name).write_bytes((MODEL_DIR / name).read_bytes())
    got = Patches(PatchesConfig(models=ModelsConfig(more_sets=[str(tmp_path)])))(box_scene_frame())
    assert isinstance(got, NoResult) and got.reason == "no model"
    assert f"the SVM in {tmp_path}" in got.detail and "other than the first set's" in got.detail


def test_keep_regions_lets_the_context_move_a_boundary_but_not_remove_a_region() -> None:
    from graspaff_perception.patches.models import keep_regions

    before = np.array([1] * 20 + [2] * 8 + [3] * 3)
    moved = np.array([1] * 22 + [2] * 6 + [1] * 3)  # region 2 shrinks to 6, region 3 goes
    got = keep_regions(before, moved, 6)
    np.testing.assert_array_equal(got[:28], moved[:28])  # 6 points are still a region
    np.testing.assert_array_equal(got[28:], moved[28:])  # 3 points never were one
    gone = np.array([1] * 25 + [2] * 3 + [1] * 3)  # region 2 down to 3 of its 8 points
    got = keep_regions(before, gone, 6)
    np.testing.assert_array_equal(got[20:28], 2)  # its 8 points are back
    np.testing.assert_array_equal(got[:20], 1)


def test_clean_components_trusts_confident_pieces_and_drops_unsure_regions() -> None:
    rng = np.random.default_rng(5)
    pts = np.vstack(
        [
            rng.uniform(0, 0.05, (400, 3)) * [1, 1, 0.1],
            rng.uniform(0, 0.05, (400, 3)) * [1, 1, 0.1] + [0.06, 0, 0],
        ]
    )
    labels = np.array([1] * 400 + [2] * 400)
    piece = np.flatnonzero(np.linalg.norm(pts - [0.09, 0.025, 0.0], axis=1) < 0.004)
    labels[piece] = 1  # a separate piece of region 1 inside region 2
    sure = np.full(len(pts), 0.99)
    kept = clean_components(pts, labels, 0.003, confidence=sure, max_confidence=0.95)
    assert (kept == labels).all()  # the labeller was sure of it: a real piece
    unsure = sure.copy()
    unsure[piece] = 0.6
    cleaned = clean_components(pts, labels, 0.003, confidence=unsure, max_confidence=0.95)
    assert (cleaned[piece] == 2).all() and (cleaned[:400] == 1).all()
    # a whole region of a few unsure points (3 % here) is a stray too, however compact
    spot = np.flatnonzero(np.linalg.norm(pts - [0.02, 0.02, 0.0], axis=1) < 0.007)
    labels = np.array([1] * 400 + [2] * 400)
    labels[spot] = 3
    kw = {"confidence": unsure, "max_confidence": 0.95, "min_region": 0.05}
    kw["min_region_confidence"] = 0.8
    unsure[spot] = 0.7
    assert (clean_components(pts, labels, 0.003, **kw)[spot] == 1).all()
    unsure[spot] = 0.97
    assert (clean_components(pts, labels, 0.003, **kw)[spot] == 3).all()


def test_a_region_of_specks_keeps_them_all() -> None:
    # a ball's lowest band seen edge-on: a speck of 5 points and 4 single points 1 cm apart
    rng = np.random.default_rng(7)
    body = rng.uniform(0, 0.05, (1500, 3)) * [1, 1, 0.02]  # one piece at 3 mm
    speck = np.column_stack([np.linspace(0.0, 0.002, 5), np.full(5, -0.002), np.zeros(5)])
    single = np.column_stack([[0.01, 0.02, 0.03, 0.04], np.full(4, -0.002), np.zeros(4)])
    pts = np.vstack([body, speck, single])
    labels = np.array([1] * 1500 + [3] * 9)
    kw = {"confidence": np.full(len(pts), 0.7), "max_confidence": 0.8}
    cleaned = clean_components(pts, labels, 0.003, **kw)
    assert (cleaned[1500:1505] == 3).all() and (cleaned[1505:] == 1).all()  # singles are strays
    kept = clean_components(pts, labels, 0.003, min_main=6, **kw)
    assert (kept == labels).all()  # its largest piece is under 6 points: none is a stray


def test_an_isolated_stray_takes_its_nearest_label() -> None:
    rng = np.random.default_rng(6)
    body = rng.uniform(0, 0.05, (300, 3)) * [1, 1, 0.1]
    stray = np.array([[0.08, 0.02, 0.0]])  # 3 cm from everything (a flying pixel)
    pts = np.vstack([body, rng.uniform(0, 0.05, (100, 3)) * [1, 1, 0.1] + [0.0, 0.06, 0], stray])
    labels = np.array([2] * 300 + [1] * 100 + [1])
    cleaned = clean_components(pts, labels, 0.003)
    assert cleaned[-1] == 2  # its nearest points are region 2's


def _grid_object() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A flat object on pixels rows 5-34 x columns 5-34 of a 40 x 40 image, 2 mm apart:
    region 3 along its top rows, region 1 elsewhere."""
    rows, cols = np.meshgrid(np.arange(5, 35), np.arange(5, 35), indexing="ij")
    pixels = np.column_stack([rows.ravel(), cols.ravel()])
    points = np.column_stack([pixels[:, 1] * 0.002, pixels[:, 0] * 0.002, np.zeros(len(pixels))])
    labels = np.where(pixels[:, 0] < 13, 3, 1)
    return points, pixels, labels


def _block(pixels: np.ndarray, rows: range, cols: range) -> np.ndarray:
    return np.isin(pixels[:, 0], rows) & np.isin(pixels[:, 1], cols)


def test_fill_islands_relabels_a_piece_ringed_by_one_region() -> None:
    points, pixels, labels = _grid_object()
    island = _block(pixels, range(24, 27), range(18, 21))
    labels[island] = 3  # ringed by region 1 at its own depth: a mislabel
    filled = fill_islands(points, pixels, labels, (40, 40), radius=0.003)
    assert (filled[island] == 1).all()
    assert (filled[~island] == labels[~island]).all()  # the main pieces are untouched


def test_fill_islands_keeps_pieces_seen_past_an_edge_or_through_a_gap() -> None:
    points, pixels, labels = _grid_object()
    edge = _block(pixels, range(32, 35), range(18, 21))  # touches the silhouette (row 34)
    step = _block(pixels, range(22, 25), range(10, 13))
    labels[edge | step] = 3
    points[step, 2] -= 0.03  # 3 cm behind the surface around it: seen through a hole
    filled = fill_islands(points, pixels, labels, (40, 40), radius=0.003)
    assert (filled == labels).all()
    # a piece at the image's own edge: what lies beyond it was not seen
    pixels = pixels - 5  # the object fills the 30 x 30 image
    labels = np.where(pixels[:, 0] >= 22, 3, 1)
    cut = _block(pixels, range(0, 3), range(10, 13))
    labels[cut] = 3
    filled = fill_islands(points, pixels, labels, (30, 30), radius=0.003)
    assert (filled[cut] == 3).all()


def test_a_blob_far_from_its_region_is_an_island_even_at_an_edge() -> None:
    points, pixels, labels = _grid_object()  # region 3's main piece: rows 5-12
    edge = _block(pixels, range(32, 35), range(18, 21))  # a 3 x 3 blob at the silhouette, 4 cm
    step = _block(pixels, range(22, 25), range(10, 13))  # away
    line = _block(pixels, range(28, 35), range(30, 31))  # a pixel wide: a face seen edge-on
    labels[edge | step | line] = 3
    points[step, 2] -= 0.03  # seen through a hole: a depth step keeps it, far or not
    far = {"radius": 0.003, "far_m": 0.03}
    filled = fill_islands(points, pixels, labels, (40, 40), **far)
    assert (filled[edge] == 1).all()
    assert (filled[~edge] == labels[~edge]).all()  # the step and the line too
    nearer = fill_islands(points, pixels, labels, (40, 40), radius=0.003, far_m=0.05)
    assert (nearer == labels).all()


def test_separating_plane_is_scikit_learns_logistic_regression() -> None:
    from sklearn.linear_model import LogisticRegression

    rng = np.random.default_rng(3)
    points = rng.uniform(-0.05, 0.05, (600, 3))
    side = points @ np.array([0.8, 0.6, 0.0]) > 0.01
    side[:12] = ~side[:12]  # a few on the wrong side
    normal, offset = separating_plane(points, side)
    x = (points - points.mean(axis=0)) / 0.01
    fit = LogisticRegression(C=100.0, tol=1e-10, max_iter=1000).fit(x, side)
    w = fit.coef_[0] / 0.01
    expected = (x @ fit.coef_[0] + fit.intercept_[0]) / np.linalg.norm(fit.coef_[0]) * 0.01
    np.testing.assert_allclose(normal, w / np.linalg.norm(w), atol=1e-6)
    np.testing.assert_allclose(points @ normal - offset, expected, atol=1e-7)
    assert abs(normal @ np.array([0.8, 0.6, 0.0])) > 0.99


def _cut_grid() -> tuple[np.ndarray, np.ndarray]:
    """A flat 6 x 6 cm grid of points 2 mm apart, cut by the plane x = 3.1 cm: region 1 on the
    near side, region 2 beyond."""
    xs = np.arange(30) * 0.002
    x, y = np.meshgrid(xs, xs, indexing="ij")
    points = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    return points, np.where(points[:, 0] < 0.031, 1, 2)


def test_snap_boundaries_straightens_a_planar_cut_and_moves_a_blob_across_it() -> None:
    points, truth = _cut_grid()
    labels = truth.copy()
    x, y = points[:, 0], points[:, 1]
    jag = np.isclose(x, 0.030) & np.isin(np.round(y / 0.002), [3, 11, 20])
    jag |= np.isclose(x, 0.032) & np.isin(np.round(y / 0.002), [7, 25])
    blob = (np.abs(x - 0.025) < 0.0015) & (np.abs(y - 0.030) < 0.0015)  # 2 x 2, 6 mm inside
    labels[jag] = 3 - labels[jag]
    labels[blob] = 2
    # a face in the cut's plane (a taller part's step) keeps its label
    step = np.column_stack([np.full(5, 0.031), np.full(5, 0.02), np.arange(1, 6) * 0.002])
    points, labels = np.vstack([points, step]), np.concatenate([labels, np.full(5, 2)])
    snapped = snap_boundaries(points, labels, radius=0.004, band=0.015)
    assert (snapped[: len(truth)] == truth).all()
    assert (snapped[len(truth) :] == 2).all()
    off = snap_boundaries(points, labels, radius=0.004, band=0.015, min_agree=1.0)
    assert (off == labels).all()  # a plane that must agree with every point changes none


def test_snap_boundaries_leaves_a_curved_boundary_alone() -> None:
    points, _ = _cut_grid()
    ring = np.linalg.norm(points[:, :2] - 0.029, axis=1) < 0.02  # a disc inside an annulus
    labels = np.where(ring, 1, 2)
    labels[np.argmin(np.abs(np.linalg.norm(points[:, :2] - 0.029, axis=1) - 0.021))] = 1
    assert (snap_boundaries(points, labels, radius=0.004, band=0.015) == labels).all()
    one = np.ones(len(points), np.int64)
    assert (snap_boundaries(points, one, radius=0.004, band=0.015) == one).all()
    empty = snap_boundaries(np.zeros((0, 3)), np.zeros(0, np.int64), 0.004, 0.015)
    assert empty.shape == (0,)


def test_fill_islands_on_no_points_returns_no_labels() -> None:
    empty = fill_islands(
        np.zeros((0, 3)), np.zeros((0, 2), np.int64), np.zeros(0, np.int64), (4, 4), 0.003
    )
    assert empty.shape == (0,)


def test_a_region_is_reported_from_min_region_points(monkeypatch) -> None:
    k = PatchesConfig().cleanup.min_region_points
    assert k >= 3  # a region's plane needs three points
    config = PatchesConfig(
        models=ModelsConfig(refine=False),
        cleanup=CleanupConfig(clean_components=False, fill_islands=False, snap_planes=False),
    )
    stage = Patches(config)

    def label(sets, target, eye, config):  # region 1 but for k points of region 2, k - 1 of 3
        labels = np.ones(len(target.points), np.int64)
        labels[:k], labels[k : 2 * k - 1] = 2, 3
        return None, labels, np.ones(len(labels))

    monkeypatch.setattr("graspaff_perception.patches.stage.label_points", label)
    regions, _ = stage.run(box_scene_frame())
    assert isinstance(regions, Regions)
    assert sorted(regions.regions) == [1, 2]
    assert len(regions.regions[2].points) == k
