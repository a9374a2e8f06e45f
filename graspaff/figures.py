"""Figures: the head-camera image with grasp regions colour-coded and the top (affordance,
region) labels sized by probability (the paper's Fig. 1 / Fig. 6); a grasp episode's
third-person view with its caption, outcome and region legend; the robot experiment's
Fig. 5 (normalised (affordance, region) weights per shape context) and Table II as bars."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from graspaff.files import atomic_path
from graspaff.types import CameraFrame, GraspAffordance, GripperPose, Regions, Selection

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: Region colours of every figure (RGB 0-1; Okabe-Ito orange, bluish green, reddish purple:
#: told apart by colour-blind readers and unlike the PR2's red, green and blue links).
REGION_COLOURS = {1: (0.90, 0.62, 0.0), 2: (0.0, 0.62, 0.45), 3: (0.80, 0.47, 0.65)}


def region_colour_255(region: int) -> tuple[int, int, int]:
    """``REGION_COLOURS[region]`` as 0-255 integers (for tinting images)."""
    r, g, b = REGION_COLOURS[region]
    return round(255 * r), round(255 * g), round(255 * b)


def project(frame: CameraFrame, points: np.ndarray) -> np.ndarray:
    """Pixel coordinates (u, v) of world ``points`` in ``frame``'s camera (behind: NaN)."""
    world_to_cam = np.linalg.inv(frame.extrinsics)
    cam = np.c_[points, np.ones(len(points))] @ world_to_cam.T
    z = cam[:, 2]
    uv = (cam[:, :3] @ frame.intrinsics.T)[:, :2] / np.where(z > 1e-6, z, np.nan)[:, None]
    return uv


def save_atomic(fig: Figure, path: Path) -> None:
    """Save ``fig`` (a pyplot-free Figure) through :func:`graspaff.files.atomic_path`."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100, format=path.suffix.lstrip(".") or "png")


def scene_figure(
    frame: CameraFrame,
    path: Path,
    regions: Regions | None = None,
    ga_r: GraspAffordance | None = None,
    selection: Selection | None = None,
    top: int = 3,
    title: str = "",
    outcome: str = "",
    pose: GripperPose | None = None,
) -> None:
    """Write the head image with ``regions`` overlaid, a legend of their colours, the grasp
    ``pose`` drawn (the pads' closing line and the approach), ``title`` and ``outcome`` above
    and the ``top`` GA_r labels below."""
    h, w = frame.rgb.shape[:2]
    legend = 0.1 + 0.32 * top  # inches of labels below the image
    header = 0.45 if title or outcome else 0.0  # inches of text above it
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    fig = Figure(figsize=(w / 100, h / 100 + legend + header))
    ax = fig.subplots()
    ax.imshow(frame.rgb)
    ax.set_xlim(0, w)
    ax.set_ylim(h, 0)
    ax.axis("off")
    if title:
        ax.set_title(title + (f"\n{outcome}" if outcome else ""), fontsize=9, loc="left")
    elif outcome:
        ax.set_title(outcome, fontsize=9, loc="left")
    if pose is not None:
        half = 0.5 * max(pose.width, 0.01) * pose.rotation[:, 1]
        ends = project(frame, np.array([pose.position - half, pose.position + half]))
        back = project(frame, np.array([pose.position - 0.06 * pose.approach, pose.position]))
        ax.plot(ends[:, 0], ends[:, 1], color="white", linewidth=2.5, marker="o", markersize=4)
        ax.annotate(
            "",
            xy=(back[1, 0], back[1, 1]),
            xytext=(back[0, 0], back[0, 1]),
            arrowprops={"arrowstyle": "->", "color": "white", "linewidth": 1.5},
        )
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
    if regions is not None and regions.regions:
        handles = [
            Patch(color=REGION_COLOURS[r], label=f"region {r}")
            for r in sorted(regions.regions)
            if r in REGION_COLOURS
        ]
        handles += [Patch(color="white", label="grasp")] if pose is not None else []
        ax.legend(handles=handles, loc="upper right", fontsize=7, framealpha=0.7)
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
    total = h / 100 + legend + header
    fig.subplots_adjust(left=0, right=1, top=1 - header / total, bottom=legend / total)
    save_atomic(fig, path)


def overview_figure(
    rgb: np.ndarray,
    path: Path,
    regions: Mapping[int, str],
    target: int,
    title: str = "",
    outcome: str = "",
) -> None:
    """Write a third-person image whose regions are already tinted in ``REGION_COLOURS``, with
    ``title`` and ``outcome`` above and a legend naming each of ``regions`` (label -> name), the
    ``target`` region marked."""
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    h, w = rgb.shape[:2]
    header = 0.45 if title or outcome else 0.0
    fig = Figure(figsize=(w / 100, h / 100 + header))
    ax = fig.subplots()
    ax.imshow(rgb)
    ax.axis("off")
    if title or outcome:
        ax.set_title("\n".join(t for t in (title, outcome) if t), fontsize=9, loc="left")
    handles = [
        Patch(
            color=REGION_COLOURS[r],
            label=f"region {r}: {name}" + (" (target)" if r == target else ""),
        )
        for r, name in sorted(regions.items())
        if r in REGION_COLOURS
    ]
    ax.legend(handles=handles, loc="upper right", fontsize=7, framealpha=0.7)
    total = h / 100 + header
    fig.subplots_adjust(left=0, right=1, top=1 - header / total, bottom=0)
    save_atomic(fig, path)


def fig5_weights(
    records: Sequence[Mapping[str, Any]], path: Path, min_weight: float = 0.05
) -> None:
    """The paper's Fig. 5 from a robot experiment's trials: per shape context, the KB's GA_r
    averaged over that context's trials (each trial's ``ga_r``, predicted from its perceived
    labels by the held-out KB) and normalised to a maximum of 1; affordances whose normalised
    weight stays below ``min_weight`` in every context are left out."""
    from graspaff.metrics import SHAPE_CONTEXTS

    sums: dict[str, dict[tuple[str, int], float]] = {}
    counts: dict[str, int] = {}
    for r in records:
        if not r.get("ga_r"):
            continue
        ctx = str(r["shape_context"])
        counts[ctx] = counts.get(ctx, 0) + 1
        acc = sums.setdefault(ctx, {})
        for a, region, p in r["ga_r"]:
            acc[(str(a), int(region))] = acc.get((str(a), int(region)), 0.0) + float(p)
    contexts = [c for c in SHAPE_CONTEXTS if c in sums]
    regions = [1, 2, 3]
    weights: dict[str, np.ndarray] = {}
    affordances = sorted({a for acc in sums.values() for a, _ in acc})
    for ctx in contexts:
        m = np.array([[sums[ctx].get((a, r), 0.0) for r in regions] for a in affordances])
        m /= max(counts[ctx], 1)
        weights[ctx] = m / m.max() if m.size and m.max() > 0 else m
    shown = [
        i
        for i, _ in enumerate(affordances)
        if any(weights[c][i].max() >= min_weight for c in contexts)
    ]
    from matplotlib.figure import Figure

    fig = Figure(
        figsize=(2.4 * max(len(contexts), 1) + 2.6, 0.32 * max(len(shown), 1) + 1.6),
        layout="constrained",
    )
    axes = fig.subplots(1, max(len(contexts), 1), squeeze=False)[0]
    image = None
    for ax, ctx in zip(axes, contexts, strict=False):
        m = weights[ctx][shown]
        image = ax.imshow(m, cmap="viridis", vmin=0, vmax=1, aspect="auto")
        ax.set_title(f"{ctx} (n={counts[ctx]})", fontsize=10)
        ax.set_xticks(range(len(regions)), [f"r{r}" for r in regions])
        ax.set_yticks(range(len(shown)), [affordances[i] for i in shown] if ax is axes[0] else [])
        for (i, j), v in np.ndenumerate(m):
            if v >= 0.1:
                ax.text(
                    j,
                    i,
                    f"{v:.2f}",
                    ha="center",
                    va="center",
                    fontsize=7,
                    color="black" if v > 0.6 else "white",
                )
    if image is not None:
        fig.colorbar(image, ax=list(axes), shrink=0.8, label="normalised weight")
    fig.suptitle("Fig. 5: normalised (affordance, region) weights per shape context", fontsize=11)
    save_atomic(fig, path)


def table2_figure(results: Mapping[str, Mapping[str, Any]], path: Path) -> None:
    """Table II as bars: per shape context, detection %, grasp % (on the detected trials, the
    paper's), their average and d_h for each labelled result (``{label: robot_trials.json}``,
    the label naming the KB), with 95 % intervals as error bars, n under every bar, a 0 %
    bar drawn as a visible stub, and the paper's numbers as black markers."""
    from graspaff.metrics import SHAPE_CONTEXTS
    from graspaff.trials.aggregate import PAPER_AVG, PAPER_DETECTION

    contexts = [c for c in SHAPE_CONTEXTS if any(c in r["per_shape"] for r in results.values())]
    contexts.append("overall")
    labels = list(results)
    panels = (
        ("detection", "detection % (expected task)", PAPER_DETECTION, "n"),
        ("grasp", "grasp % (detected trials)", None, "n_detected_grasp"),
        ("avg", "average % (detection, grasp)", PAPER_AVG, None),
        ("d_h", "d_h of the chosen region", None, "n"),
    )
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 7))
    axes = fig.subplots(2, 2).ravel()
    x = np.arange(len(contexts))
    width = 0.8 / max(len(labels), 1)
    for ax, (key, title, paper, n_key) in zip(axes, panels, strict=True):
        top = 105.0
        if key == "d_h":  # scaled to the largest d_h (at least 0.05), so small ones show
            highest = [
                float(s[key])
                for r in results.values()
                for s in [r["overall"], *r["per_shape"].values()]
                if s.get(key) is not None
            ]
            top = max(0.05, 1.3 * max(highest, default=0.0))
        for k, label in enumerate(labels):
            r = results[label]
            rows = [r["overall"] if c == "overall" else r["per_shape"].get(c, {}) for c in contexts]
            vals = np.array([np.nan if s.get(key) is None else float(s[key]) for s in rows])
            lo_hi = [s.get(f"{key}_ci") for s in rows]
            err = np.array(
                [
                    [v - ci[0], ci[1] - v] if ci is not None and np.isfinite(v) else [0.0, 0.0]
                    for v, ci in zip(vals, lo_hi, strict=True)
                ]
            ).T.clip(min=0.0)
            xs = x - 0.4 + width * (k + 0.5)
            stub = np.where(vals == 0, top * 0.008, vals)  # a 0 % bar stays visible
            bars = ax.bar(xs, stub, width, label=label, yerr=err, capsize=2, ecolor="0.3")
            for bar, v, s in zip(bars, vals, rows, strict=True):
                if n_key is not None and s.get(n_key) is not None:
                    ax.annotate(
                        f"n={s[n_key]}",
                        (bar.get_x() + bar.get_width() / 2, 0),
                        xytext=(0, -9),
                        textcoords="offset points",
                        ha="center",
                        fontsize=6,
                    )
                if v == 0:
                    ax.annotate(
                        "0",
                        (bar.get_x() + bar.get_width() / 2, top * 0.01),
                        ha="center",
                        va="bottom",
                        fontsize=6,
                    )
        if paper is not None:
            px = [i for i, c in enumerate(contexts) if c in paper]
            ax.scatter(
                px,
                [paper[contexts[i]] for i in px],
                marker="_",
                s=400,
                color="black",
                linewidths=2.5,
                label="paper",
                zorder=3,
            )
        ax.set_xticks(x, contexts, fontsize=8)
        ax.tick_params(axis="x", pad=12)
        ax.set_title(title, fontsize=10)
        ax.set_ylim(0, top)
        ax.grid(axis="y", alpha=0.3)
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=min(len(names), 6), fontsize=8)
    fig.suptitle(
        "Table II (simulated) beside the paper; bars: KB/features, error bars: 95 % intervals",
        fontsize=11,
    )
    fig.subplots_adjust(bottom=0.14, hspace=0.45, top=0.9)
    save_atomic(fig, path)
