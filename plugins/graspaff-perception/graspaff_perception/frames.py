"""Frame checks and the ground truth a simulated frame carries.

The core's :class:`CameraFrame` has an optional :class:`~graspaff.types.Truth` (``values``:
attribute values, ``region_mask``: per-pixel grasp regions of the target, ...), which the
simulator fills; :func:`with_truth` attaches it, :func:`frame_truth` reads it.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from graspaff.types import CameraFrame, NoResult, Truth
from graspaff_perception.geometry import finite_rows


def with_truth(frame: CameraFrame, truth: Truth) -> CameraFrame:
    """``frame`` with ``truth`` attached."""
    return dataclasses.replace(frame, truth=truth)


def frame_truth(frame: CameraFrame) -> Truth | None:
    """The ground truth attached to ``frame`` (``truth`` attribute), or None."""
    truth = getattr(frame, "truth", None)
    return truth if isinstance(truth, Truth) else None


def check_frame(frame: Any, stage: str, *, need_depth: bool = True) -> NoResult | None:
    """A NoResult saying what is wrong with ``frame``, or None when it is usable."""
    if not isinstance(frame, CameraFrame):
        return NoResult(stage, "bad input", f"expected a CameraFrame, got {type(frame).__name__}")
    rgb = np.asarray(frame.rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.shape[0] < 8 or rgb.shape[1] < 8:
        return NoResult(stage, "bad image", f"rgb has shape {rgb.shape}, expected (H, W, 3)")
    if rgb.dtype != np.uint8:
        return NoResult(stage, "bad image", f"rgb has dtype {rgb.dtype}, expected uint8")
    if need_depth:
        depth = np.asarray(frame.depth)
        if depth.shape != rgb.shape[:2]:
            return NoResult(
                stage, "bad depth", f"depth shape {depth.shape} != image {rgb.shape[:2]}"
            )
        if np.asarray(frame.intrinsics).shape != (3, 3) or np.asarray(frame.extrinsics).shape != (
            4,
            4,
        ):
            return NoResult(stage, "bad camera", "intrinsics must be 3x3 and extrinsics 4x4")
        if not (np.isfinite(frame.intrinsics).all() and np.isfinite(frame.extrinsics).all()):
            return NoResult(stage, "bad camera", "non-finite intrinsics or extrinsics")
    seg = np.asarray(frame.segmentation)
    if seg.shape != rgb.shape[:2]:
        return NoResult(stage, "bad segmentation", f"shape {seg.shape} != image {rgb.shape[:2]}")
    return None


def finite_cloud(
    frame: CameraFrame, mask: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """World points of the valid, finite depth pixels (under ``mask``) and their pixel indices
    ``(v, u)`` as an ``(N, 2)`` array."""
    if mask is None:
        depth = np.asarray(frame.depth)
        with np.errstate(invalid="ignore"):
            v, u = mask_pixels(np.isfinite(depth) & (depth > 0))
    else:
        v, u = mask_pixels(mask)
    return pixel_cloud(frame, v, u)


def mask_pixels(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rows and columns of a 2-D mask's set pixels, row by row: ``np.nonzero(mask)``, from
    the flat indices (several times faster for an image)."""
    mask = np.asarray(mask, dtype=bool)
    v, u = np.divmod(np.flatnonzero(mask), mask.shape[1])
    return v, u


def grid_cloud(frame: CameraFrame, rows: range, cols: range) -> tuple[np.ndarray, np.ndarray]:
    """:func:`pixel_cloud` of the grid ``rows`` x ``cols`` (increasing ranges of the image's
    rows and columns), row by row (the order ``np.nonzero`` gives a mask of them): the depths
    read as one strided slice."""
    depth = np.asarray(frame.depth)
    grid = depth[rows.start : rows.stop : rows.step, cols.start : cols.stop : cols.step]
    z = grid.ravel().astype(np.float64)
    with np.errstate(invalid="ignore"):
        at = np.flatnonzero(np.isfinite(z) & (z > 0))
    r, c = np.divmod(at, grid.shape[1])
    return _cloud(frame, rows.start + r * rows.step, cols.start + c * cols.step, z[at])


def pixel_cloud(frame: CameraFrame, v: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`finite_cloud` of the pixels ``(v[i], u[i])`` (in that order): only their depths
    are read."""
    z = np.asarray(frame.depth)[v, u].astype(np.float64)
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(z) & (z > 0)
    return _cloud(frame, v[valid], u[valid], z[valid])


def _cloud(
    frame: CameraFrame, v: np.ndarray, u: np.ndarray, z: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """World points of the pixels ``(v, u)`` at the valid depths ``z``, with their pixels."""
    k = frame.intrinsics
    cam = np.empty((len(z), 4))
    cam[:, 0], cam[:, 1] = (u - k[0, 2]) * z / k[0, 0], (v - k[1, 2]) * z / k[1, 1]
    cam[:, 2], cam[:, 3] = z, 1.0
    # a contiguous copy of the product's first three columns: numpy picks the rows of a
    # strided (N, 3) view one element at a time, several times slower
    pts = np.ascontiguousarray((cam @ np.asarray(frame.extrinsics, dtype=np.float64).T)[:, :3])
    ok = finite_rows(pts)
    return np.compress(ok, pts, axis=0), np.stack([v[ok], u[ok]], axis=1)
