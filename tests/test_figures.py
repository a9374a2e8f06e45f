"""The scene and overview figures: regions, their legend, the grasp, title and outcome."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from graspaff.figures import REGION_COLOURS, overview_figure, region_colour_255, scene_figure
from graspaff.types import CameraFrame, GraspAffordance, GripperPose, Region, Regions, Selection


def frame() -> CameraFrame:
    k = np.array([[100.0, 0, 80], [0, 100.0, 60], [0, 0, 1]])
    ext = np.eye(4)
    ext[:3, 3] = [0.0, 0.0, -1.0]  # 1 m before the object, looking along +z
    return CameraFrame(
        np.full((120, 160, 3), 90, np.uint8),
        np.ones((120, 160)),
        np.zeros((120, 160), np.int32),
        k,
        ext,
    )


def test_a_scene_figure_with_everything_is_written(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    regions = Regions({r: Region(r, rng.normal(0, 0.05, (50, 3))) for r in (1, 2, 3)})
    ga = GraspAffordance(
        ("to_pour", "to_cut"), (1, 2, 3), np.full((2, 3), 1 / 6), np.array([0.5, 0.5])
    )
    pose = GripperPose(np.zeros(3), np.eye(3), width=0.05, region=2)
    out = tmp_path / "scene.png"
    scene_figure(
        frame(),
        out,
        regions,
        ga,
        Selection("to_pour", 2, 1 / 6, False),
        title="mug in the kitchen (trial mug-kitchen-000)",
        outcome="held region 2",
        pose=pose,
    )
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_region_colours_are_not_the_robots_red_green_blue() -> None:
    for r in REGION_COLOURS:
        rgb = np.array(region_colour_255(r))
        assert not any(np.array_equal(rgb, c) for c in ([255, 0, 0], [0, 255, 0], [0, 0, 255]))
    assert len({region_colour_255(r) for r in REGION_COLOURS}) == len(REGION_COLOURS)


def test_the_overview_figure_has_its_caption_above_the_image_and_a_region_legend(
    tmp_path: Path,
) -> None:
    import cv2

    rgb = np.full((120, 160, 3), 90, np.uint8)
    plain, captioned = tmp_path / "plain.png", tmp_path / "overview.png"
    regions = {1: "handle", 2: "body", 3: "rim"}
    overview_figure(rgb, plain, regions, 2)
    overview_figure(rgb, captioned, regions, 2, title="mug in the kitchen", outcome="held")
    no_caption, image = cv2.imread(str(plain)), cv2.imread(str(captioned))
    assert no_caption.shape[:2] == (120, 160)
    assert image.shape[:2] == (165, 160)  # 0.45 in of caption at 100 dpi
    header = image[:45]
    assert (header < 60).any()  # dark caption text on the white header
    legend = {tuple(int(c) for c in px) for px in no_caption.reshape(-1, 3)}
    for r in regions:  # each region's colour in the legend (BGR), over the grey image
        assert tuple(reversed(region_colour_255(r))) in legend
