"""How a robot trial is judged: the chosen region against what the camera saw, and the task
against the catalogue's shares."""

from __future__ import annotations

import numpy as np

from graspaff.trials.runner import RegionScorer, TrialTruth, judge_task
from graspaff.types import CameraFrame, Region, Regions, Truth


def quad(z: float) -> tuple[np.ndarray, np.ndarray]:
    """A square at depth ``z`` facing a camera at the origin (normal towards -z)."""
    s = 0.2 * z
    vertices = np.array([[-s, -s, z], [s, -s, z], [s, s, z], [-s, s, z]])
    return vertices, np.array([[0, 2, 1], [0, 3, 2]])


def concave_truth() -> TrialTruth:
    """A cup seen from the side, reduced to two region-2 walls that both face the camera: the
    near outer wall (z = 1.0) and the far inner wall (z = 1.3), hidden behind the near one."""
    (v1, f1), (v2, f2) = quad(1.0), quad(1.3)
    vertices, faces = np.vstack([v1, v2]), np.vstack([f1, f2 + 4])
    return TrialTruth(
        values={},
        location="kitchen",
        affordances=["to_pour"],
        expected=["to_pour"],
        acceptable=["to_pour", "to_contain"],
        region_of={"to_pour": 2, "to_contain": 3},
        vertices=vertices,
        faces=faces,
        face_regions=np.full(len(faces), 2),
        pose=np.eye(4),
        size=0.5,
    )


def near_wall_frame() -> CameraFrame:
    """What the camera renders: only the near wall, every pixel of it region 2."""
    h = w = 40
    intrinsics = np.array([[100.0, 0, 20.0], [0, 100.0, 20.0], [0, 0, 1]])
    depth = np.zeros((h, w))
    depth[1:39, 1:39] = 1.0
    region_mask = np.where(depth > 0, 2, 0).astype(np.int8)
    return CameraFrame(
        rgb=np.zeros((h, w, 3), np.uint8),
        depth=depth,
        segmentation=(depth > 0).astype(np.int32),
        intrinsics=intrinsics,
        extrinsics=np.eye(4),
        target_id=1,
        truth=Truth(region_mask=region_mask),
    )


def test_a_concave_objects_hidden_faces_do_not_count_as_region_points() -> None:
    frame, truth = near_wall_frame(), concave_truth()
    seen = frame.point_cloud(np.asarray(frame.truth.region_mask) == 2)  # type: ignore[union-attr]
    regions = Regions({2: Region(2, seen)})
    camera = np.zeros(3)
    visible = RegionScorer(regions, truth, camera, seed=0, frame=frame)
    assert visible(2) < 0.01  # the patch is exactly the region the camera saw
    mesh_only = RegionScorer(regions, truth, camera, seed=0)  # back-face culling only
    assert mesh_only(2) > 0.5  # the hidden inner wall counted: 0.3 m off, d_h > 0.2
    assert visible(1) == 1.0  # a region not found is MISSING


def test_a_region_the_camera_did_not_see_is_off() -> None:
    frame, truth = near_wall_frame(), concave_truth()
    seen = frame.point_cloud(np.asarray(frame.truth.region_mask) == 2)  # type: ignore[union-attr]
    scorer = RegionScorer(Regions({3: Region(3, seen)}), truth, np.zeros(3), 0, frame=frame)
    assert scorer(3) == 1.0  # labelled 3 where the map shows no region 3


def test_the_task_is_judged_against_the_shares() -> None:
    truth = concave_truth()
    assert judge_task(truth, "to_pour", 2) == {"detection": True, "acceptable": True, "pair": True}
    assert judge_task(truth, "to_pour", 1)["pair"] is False
    assert judge_task(truth, "to_contain", 3) == {
        "detection": False,
        "acceptable": True,
        "pair": False,
    }
    assert judge_task(truth, None, None) == {"detection": False, "acceptable": False, "pair": False}


def test_an_environment_whose_truth_lacks_the_mesh_cannot_be_judged() -> None:
    import pytest

    from graspaff.trials.runner import judge_truth

    class NoMesh:
        def truth(self) -> Truth:
            return Truth(object="mug", values={"location": "kitchen"})

    with pytest.raises(ValueError, match="no values, mesh and object_pose"):
        judge_truth(NoMesh(), "mug")  # type: ignore[arg-type]
