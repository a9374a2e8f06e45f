import dataclasses

import numpy as np
import pytest
from graspaff_perception.grasp_pose import DominantPlane, DominantPlaneConfig
from graspaff_perception.synthetic import blank_frame

from graspaff.types import GripperPose, NoResult, Region


def planar_patch(
    width: float, length: float, n: int = 400, seed: int = 0, z: float = 0.10
) -> np.ndarray:
    """A horizontal rectangular patch at height z: length along x, width along y."""
    rng = np.random.default_rng(seed)
    pts = np.column_stack(
        [
            rng.uniform(-length / 2, length / 2, n),
            rng.uniform(-width / 2, width / 2, n),
            np.full(n, z),
        ]
    )
    return pts + rng.normal(0, 0.0005, pts.shape)


@pytest.mark.parametrize("method", ["pca", "ransac"])
def test_pose_from_known_planar_patch(method: str) -> None:
    pts = planar_patch(width=0.04, length=0.12)
    pose = DominantPlane(DominantPlaneConfig(method=method, insert_depth_m=0.01))(
        Region(1, pts), blank_frame(eye=(-0.5, 0.0, 0.6))
    )
    assert isinstance(pose, GripperPose)
    # approach straight down (against the upward normal that faces the camera)
    np.testing.assert_allclose(pose.approach, [0, 0, -1], atol=0.02)
    # closing axis across the narrow width (y), up to sign
    assert abs(pose.rotation[:, 1] @ [0, 1, 0]) > 0.99
    np.testing.assert_allclose(pose.rotation.T @ pose.rotation, np.eye(3), atol=1e-9)
    assert np.linalg.det(pose.rotation) == pytest.approx(1.0)
    np.testing.assert_allclose(pose.position, [0, 0, 0.09], atol=0.004)
    assert pose.width == pytest.approx(0.04 * 0.96, abs=0.003)  # 2-98 percentile extent
    assert pose.pre_grasp_offset == pytest.approx(0.10)


def test_pose_of_vertical_patch_faces_camera() -> None:
    rng = np.random.default_rng(1)
    # a vertical patch in the plane x = 0.05 (a box side facing -x, where the camera is)
    pts = np.column_stack(
        [np.full(300, 0.05), rng.uniform(-0.02, 0.02, 300), rng.uniform(0.0, 0.1, 300)]
    )
    pose = DominantPlane(DominantPlaneConfig(arm_offset_right_m=0.0))(
        Region(2, pts), blank_frame(eye=(-0.6, 0.0, 0.3))
    )
    assert isinstance(pose, GripperPose)
    # a side grasp from the camera's side, tilted 15 degrees down (forearm above the support)
    t = DominantPlaneConfig().side_tilt_rad
    np.testing.assert_allclose(pose.approach, [np.cos(t), 0, -np.sin(t)], atol=0.02)
    assert abs(pose.rotation[:, 1] @ [0, 1, 0]) > 0.99  # closing horizontal, across the patch
    # the pre-grasp lies back along the approach, towards the camera
    pre = pose.position - pose.pre_grasp_offset * pose.approach
    assert pre[0] < pose.position[0] and pre[2] > pose.position[2]


def test_too_wide_patch_is_rejected() -> None:
    out = DominantPlane(DominantPlaneConfig())(Region(2, planar_patch(0.12, 0.2)), blank_frame())
    assert isinstance(out, NoResult) and out.reason == "patch too wide"


def test_too_small_patch_is_rejected() -> None:
    out = DominantPlane(DominantPlaneConfig())(
        Region(2, planar_patch(0.02, 0.02, n=4)), blank_frame()
    )
    assert isinstance(out, NoResult) and out.reason == "patch too small"


def test_all_nan_patch_is_rejected() -> None:
    out = DominantPlane(DominantPlaneConfig())(Region(2, np.full((50, 3), np.nan)), blank_frame())
    assert isinstance(out, NoResult) and out.reason == "patch too small"


def test_patch_facing_the_support_is_rejected() -> None:
    # the bottom of an object: outward normal points down, approach would come from below
    pts = planar_patch(0.04, 0.06, z=0.0)
    out = DominantPlane(DominantPlaneConfig())(
        Region(3, pts, normal=np.array([0.0, 0.0, -1.0])), blank_frame()
    )
    assert isinstance(out, NoResult) and out.reason == "faces the support"


def test_bad_config_raises_at_build() -> None:
    with pytest.raises(ValueError):
        DominantPlane(DominantPlaneConfig(method="svd"))


def _box_patch(frame, select):
    from graspaff_perception.frames import finite_cloud

    pts, _ = finite_cloud(frame, frame.segmentation == frame.target_id)
    return pts[select(pts)]


def test_support_from_ransac_and_top_grasp_on_box_lid() -> None:
    from graspaff_perception.synthetic import box_scene_frame

    frame = box_scene_frame(size=(0.06, 0.04, 0.08))
    lid = _box_patch(frame, lambda p: p[:, 2] > 0.079)
    dp = DominantPlane(DominantPlaneConfig())
    scene = dp._scene(frame, lid)
    assert scene.support_z == pytest.approx(0.0, abs=0.002)  # the table plane, by RANSAC
    pose = dp(Region(1, lid), frame)
    assert isinstance(pose, GripperPose)
    np.testing.assert_allclose(pose.approach, [0, 0, -1], atol=1e-6)
    assert abs(pose.rotation[:, 1] @ [0, 1, 0]) > 0.99  # across the 4 cm side
    assert pose.width == pytest.approx(0.04, abs=0.006)
    assert pose.position[2] == pytest.approx(0.07, abs=0.005)


def test_low_patch_gets_a_top_grasp_not_a_side_grasp() -> None:
    from graspaff_perception.synthetic import box_scene_frame

    # the bottom 2 cm of the box's front: a side approach would put the fingers into the table
    frame = box_scene_frame(size=(0.06, 0.04, 0.08))
    base = _box_patch(frame, lambda p: (p[:, 2] < 0.02) & (p[:, 0] < -0.029))
    pose = DominantPlane(DominantPlaneConfig())(Region(3, base), frame)
    assert isinstance(pose, GripperPose)
    assert pose.approach[2] < -0.99
    reach = 0.0193 - 1.87 * pose.width**2  # the closed fingertips stay above the support
    assert pose.position[2] - reach >= 0.0015 - 1e-9


def test_side_grasp_on_tall_front_face_comes_from_the_robot() -> None:
    from graspaff_perception.synthetic import box_scene_frame

    frame = box_scene_frame(size=(0.05, 0.05, 0.16))
    front = _box_patch(frame, lambda p: (p[:, 0] < -0.024) & (p[:, 2] > 0.03) & (p[:, 2] < 0.1))
    pose = DominantPlane(DominantPlaneConfig(arm_offset_right_m=0.0))(Region(2, front), frame)
    assert isinstance(pose, GripperPose)
    assert pose.approach[0] > 0.9 and pose.approach[2] < 0  # from the camera, tilted down
    assert abs(pose.rotation[:, 1][2]) < 1e-6  # horizontal closing axis
    assert pose.width == pytest.approx(0.05, abs=0.01)
    # the tool point is inside the box (half its width behind the front face)
    assert pose.position[0] == pytest.approx(0.0, abs=0.012)


def test_rim_gets_a_radial_pinch_on_the_near_wall() -> None:
    ang = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    r = 0.04
    rim = np.column_stack([r * np.cos(ang), r * np.sin(ang), np.full(200, 0.10)])
    pose = DominantPlane(DominantPlaneConfig(arm_offset_right_m=0.0))(
        Region(1, rim), blank_frame(eye=(-0.6, 0.0, 0.5))
    )
    assert isinstance(pose, GripperPose)
    np.testing.assert_allclose(pose.approach, [0, 0, -1], atol=1e-6)
    assert pose.position[0] == pytest.approx(-r, abs=0.003)  # the wall nearest the camera
    assert abs(pose.rotation[:, 1] @ [1, 0, 0]) > 0.99  # closing radially


def test_wide_low_patch_gets_no_side_grasp_into_the_support() -> None:
    from graspaff_perception.synthetic import box_scene_frame

    # a 12 cm wide, 2 cm tall box: too wide for a top grasp, too low for a side grasp
    frame = box_scene_frame(size=(0.12, 0.12, 0.02))
    top = _box_patch(frame, lambda p: p[:, 2] > 0.019)
    out = DominantPlane(DominantPlaneConfig())(Region(1, top), frame)
    assert isinstance(out, NoResult) and out.reason == "patch too wide"
    assert "into the support" in out.detail


def test_round_sections_are_told_from_corners() -> None:
    from graspaff_perception.grasp_pose import _round_section

    ang = np.linspace(-0.2, np.pi + 0.2, 60)  # the near half of a 7 cm ball's equator
    arc = np.column_stack([0.3 + 0.035 * np.cos(ang), 0.1 + 0.035 * np.sin(ang), np.zeros(60)])
    got = _round_section(arc, 0.085)
    assert got is not None
    np.testing.assert_allclose(got[0], [0.3, 0.1], atol=1e-6)
    assert got[1] == pytest.approx(0.035, abs=1e-6)
    t = np.linspace(0, 0.05, 30)  # a box corner seen from outside: two perpendicular faces
    corner = np.vstack([np.column_stack([t, 0 * t, 0 * t]), np.column_stack([0 * t, t, 0 * t])])
    assert _round_section(corner, 0.085) is None
    assert _round_section(arc * [3, 3, 1], 0.085) is None  # too wide for the gripper


def test_column_percentiles_are_numpys() -> None:
    from graspaff_perception.geometry import column_percentiles

    rng = np.random.default_rng(5)
    q = np.array([0.0, 2.0, 37.5, 50.0, 98.0, 100.0])
    for _ in range(50):
        n, cols = int(rng.integers(1, 40)), int(rng.integers(1, 5))
        values = rng.normal(size=(n, cols))
        keep = rng.random((n, cols)) < 0.5
        keep[rng.integers(n)] = True  # every column keeps a row
        got = column_percentiles(values, keep, q)
        want = np.stack([np.percentile(values[keep[:, j], j], q) for j in range(cols)], 1)
        np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(
        column_percentiles(values, None, q), np.percentile(values, q, axis=0)
    )


def test_pixel_clouds_match_the_masked_cloud() -> None:
    from graspaff_perception.frames import finite_cloud, grid_cloud, pixel_cloud
    from graspaff_perception.synthetic import box_scene_frame

    frame = box_scene_frame()
    depth = np.array(frame.depth, dtype=np.float32)
    depth[5:9, 7:30] = np.nan  # invalid pixels are left out either way
    depth[20:22, :] = 0.0
    frame = dataclasses.replace(frame, depth=depth)
    height, width = depth.shape
    for rows, cols in [(range(3, 100, 3), range(10, 150, 2)), (range(height), range(0, width, 7))]:
        mask = np.zeros(depth.shape, bool)
        mask[rows.start : rows.stop : rows.step, cols.start : cols.stop : cols.step] = True
        want = finite_cloud(frame, mask)
        v, u = np.meshgrid(np.asarray(rows), np.asarray(cols), indexing="ij")
        for got in (grid_cloud(frame, rows, cols), pixel_cloud(frame, v.ravel(), u.ravel())):
            for a, b in zip(got, want, strict=True):
                np.testing.assert_array_equal(a, b)
    pts, pix = finite_cloud(frame)
    assert len(pts) == np.sum(np.isfinite(depth) & (depth > 0)) and pix.shape == (len(pts), 2)
