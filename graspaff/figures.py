"""Figures: the head-camera image with grasp regions colour-coded and the top (affordance,
region) labels sized by probability (the paper's Fig. 1 / Fig. 6)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from graspaff.types import CameraFrame, GraspAffordance, Regions, Selection

#: Region colours used by every figure: 1 red, 2 green, 3 blue.
REGION_COLOURS = {1: (0.90, 0.16, 0.16), 2: (0.16, 0.78, 0.24), 3: (0.16, 0.35, 0.94)}


def project(frame: CameraFrame, points: np.ndarray) -> np.ndarray:
    """Pixel coordinates (u, v) of world ``points`` in ``frame``'s camera (behind: NaN)."""
    world_to_cam = np.linalg.inv(frame.extrinsics)
    cam = np.c_[points, np.ones(len(points))] @ world_to_cam.T
    z = cam[:, 2]
    uv = (cam[:, :3] @ frame.intrinsics.T)[:, :2] / np.where(z > 1e-6, z, np.nan)[:, None]
    return uv


def save_atomic(fig: Figure, path: Path) -> None:
    """Save ``fig`` (a pyplot-free Figure) through a temporary file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=100)
        os.replace(tmp, path)
    finally:
        Path(tmp).unlink(missing_ok=True)


def scene_figure(
    frame: CameraFrame,
    path: Path,
    regions: Regions | None = None,
    ga_r: GraspAffordance | None = None,
    selection: Selection | None = None,
    top: int = 3,
) -> None:
    """Write the head image with ``regions`` overlaid and the ``top`` GA_r labels."""
    h, w = frame.rgb.shape[:2]
    legend = 0.1 + 0.32 * top  # inches of labels below the image
    fig = Figure(figsize=(w / 100, h / 100 + legend))
    ax = fig.subplots()
    ax.imshow(frame.rgb)
    ax.set_xlim(0, w)
    ax.set_ylim(h, 0)
    ax.axis("off")
    if regions is not None:
        for label, patch in regions.regions.items():
            uv = project(frame, patch.points)
            colour = REGION_COLOURS.get(label, (1.0, 1.0, 0.0))
            ax.scatter(uv[:, 0], uv[:, 1], s=2, color=colour, alpha=0.6, linewidths=0)
            if len(uv):
                cx, cy = np.nanmean(uv, axis=0)
                ax.text(
                    cx,
                    cy,
                    str(label),
                    color="white",
                    fontsize=9,
                    weight="bold",
                    ha="center",
                    va="center",
                    bbox={"facecolor": colour, "alpha": 0.8, "pad": 1, "linewidth": 0},
                )
    if ga_r is not None:
        ranked = ga_r.ranked()[:top]
        for k, (affordance, region, p) in enumerate(ranked):
            chosen = selection is not None and (affordance, region) == (
                selection.affordance,
                selection.region,
            )
            ax.text(
                0.01,
                -(0.05 + 0.32 * k) * 100 / h,
                f"{affordance}, region {region}: {p:.2f}" + ("  ← chosen" if chosen else ""),
                transform=ax.transAxes,
                fontsize=8 + 8 * p,
                va="top",
                color=REGION_COLOURS.get(region, (0.0, 0.0, 0.0)),
            )
    fig.subplots_adjust(left=0, right=1, top=1, bottom=legend / (h / 100 + legend))
    save_atomic(fig, path)
