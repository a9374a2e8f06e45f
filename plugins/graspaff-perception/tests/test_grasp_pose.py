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
    pose = DominantPlane(DominantPlaneConfig())(Region(2, pts), blank_frame(eye=(-0.6, 0.0, 0.3)))
    assert isinstance(pose, GripperPose)
    np.testing.assert_allclose(pose.approach, [1, 0, 0], atol=0.02)
    assert abs(pose.rotation[:, 1] @ [0, 1, 0]) > 0.99  # narrow width is y (4 cm < 10 cm)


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
