"""Synthetic frames (ray-cast boxes on a table, blank frames) for tests and benchmarks; no
simulator needed."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from graspaff.types import CameraFrame


def look_at_extrinsics(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Camera-to-world (OpenCV: x right, y down, z forward) looking from eye at target."""
    z = target - eye
    z = z / np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    m = np.eye(4)
    m[:3, :3] = np.stack([x, y, z], axis=1)
    m[:3, 3] = eye
    return m


def blank_frame(h: int = 60, w: int = 80, eye=(-0.6, 0.0, 0.5)) -> CameraFrame:
    k = np.array([[60.0, 0, w / 2], [0, 60.0, h / 2], [0, 0, 1]])
    return CameraFrame(
        rgb=np.zeros((h, w, 3), np.uint8),
        depth=np.zeros((h, w)),
        segmentation=np.zeros((h, w), np.int32),
        intrinsics=k,
        extrinsics=look_at_extrinsics(np.array(eye), np.zeros(3)),
    )


def box_scene_frame(
    h: int = 120, w: int = 160, size=(0.06, 0.04, 0.08), lift: float = 0.0
) -> CameraFrame:
    """A ray-cast depth image of a box resting on a table (plane z=0) at the origin, or
    floating ``lift`` above it (as a ball's lowest visible point is above the table)."""
    half = np.array(size) / 2
    lo, hi = np.array([-half[0], -half[1], lift]), np.array([half[0], half[1], lift + size[2]])
    return boxes_scene_frame([(lo, hi, 7)], h, w)


def boxes_scene_frame(
    boxes: Sequence[tuple[ArrayLike, ArrayLike, int]],
    h: int = 120,
    w: int = 160,
    focal: float = 140.0,
) -> CameraFrame:
    """A ray-cast depth image of axis-aligned boxes ``(lo, hi, segmentation id)`` over a
    table (plane z=0, id 1), seen from the head camera's side; the target is id 7."""
    eye = np.array([-0.5, 0.05, 0.45])
    ext = look_at_extrinsics(eye, np.array([0.0, 0.0, 0.04]))
    k = np.array([[focal, 0, w / 2], [0, focal, h / 2], [0, 0, 1]])
    v, u = np.mgrid[0:h, 0:w]
    rays_cam = np.stack(
        [(u - k[0, 2]) / k[0, 0], (v - k[1, 2]) / k[1, 1], np.ones_like(u, float)], -1
    )
    rays = rays_cam @ ext[:3, :3].T
    t_table = -eye[2] / rays[..., 2]
    on_table = (
        (t_table > 0)
        & (np.abs(eye[0] + t_table * rays[..., 0]) < 0.4)
        & (np.abs(eye[1] + t_table * rays[..., 1]) < 0.4)
    )
    t = np.where(on_table, t_table, np.inf)
    seg = np.where(on_table, 1, 0).astype(np.int32)
    for lo, hi, ident in boxes:
        with np.errstate(divide="ignore", invalid="ignore"):
            t0 = (np.asarray(lo) - eye) / rays
            t1 = (np.asarray(hi) - eye) / rays
        tmin = np.nanmax(np.minimum(t0, t1), axis=-1)
        tmax = np.nanmin(np.maximum(t0, t1), axis=-1)
        hit = (tmax >= tmin) & (tmin > 0) & (tmin < t)
        t = np.where(hit, tmin, t)
        seg = np.where(hit, ident, seg)
    depth = np.where(np.isfinite(t), t, 0.0) * rays_cam[..., 2]  # z along the optical axis
    rgb = np.full((h, w, 3), 128, np.uint8)
    return CameraFrame(
        rgb=rgb, depth=depth, segmentation=seg, intrinsics=k, extrinsics=ext, target_id=7
    )
