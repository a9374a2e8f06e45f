"""The typed objects that pass between the stages of Algorithm 1.

Every stage returns either its result or a :class:`NoResult` carrying the reason, so a pipeline
can report a failed stage without an exception escaping it.  Arrays are numpy arrays in SI units
(metres, radians) and world coordinates unless a field says otherwise.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from graspaff.grasping import SurfaceContext

FloatArray = npt.NDArray[np.float64]

#: The attributes a world (or an image) is described by, in the dataset's vocabulary.
ATTRIBUTES: tuple[str, ...] = ("shape", "material", "texture", "category", "location")


@dataclass(frozen=True)
class NoResult:
    """A stage could not produce its result: ``stage`` names it, ``reason`` says why."""

    stage: str
    reason: str
    detail: str = ""

    def __str__(self) -> str:
        return f"{self.stage}: {self.reason}" + (f" ({self.detail})" if self.detail else "")


@dataclass(frozen=True)
class ObjectMesh:
    """The target's triangle mesh in its own frame, with the grasp region of every face."""

    vertices: FloatArray  # (V, 3) metres, object frame
    faces: npt.NDArray[np.integer[Any]]  # (F, 3) vertex indices
    face_regions: npt.NDArray[np.integer[Any]]  # (F,) region label 1-3 of each face, 0 for none


@dataclass(frozen=True)
class Truth:
    """What a simulator knows of an episode and a real camera does not give.

    A simulator attaches one to every frame it renders (``CameraFrame.truth``) and returns one
    from ``Environment.truth()``; a field is None where that source does not know it.  Stages
    that read a field name it in their ``simulator_truth`` and return a :class:`NoResult` when
    it is None, so an oracle run on real frames says what it lacks."""

    #: The target's catalogue class (``"mug"``).  Frames and ``truth()``; ``run.json``'s
    #: ``object``.
    object: str | None = None
    #: The scene the episode happens in (``"kitchen"``).  Frames and ``truth()``; no shipped
    #: stage reads it.
    scene: str | None = None
    #: The target's attribute values by attribute (:data:`ATTRIBUTES`: shape, material,
    #: texture, category, location).  Frames and ``truth()``; read by ``perception=oracle``
    #: and by the robot trials' judge.
    values: Mapping[str, str] | None = None
    #: ``(H, W)`` grasp region 1-3 of every target pixel of this frame, 0 elsewhere.  Frames
    #: only; read by ``regions=oracle`` and by the d_h scorers (robot trials, eval_perception).
    region_mask: npt.NDArray[np.integer[Any]] | None = None
    #: ``(4, 4)`` object-to-world pose when observed.  ``truth()``; the robot trials' judge
    #: places :attr:`mesh` with it.
    object_pose: FloatArray | None = None
    #: The target's labelled mesh.  ``truth()``; the robot trials' judge scores regions on
    #: its camera-facing faces when a frame has no :attr:`region_mask`.
    mesh: ObjectMesh | None = None
    #: The target's labelled surface samples (world, current pose).  Frames; read by
    #: ``grasp_pose=simulator``.
    surface: SurfaceContext | None = None
    #: Height (world z, metres) of the top of the support the target rests on.  Frames and
    #: ``truth()``; read by ``grasp_pose=simulator``.
    support_z: float | None = None


@dataclass(frozen=True)
class CameraFrame:
    """One camera's view: RGB, depth, segmentation and the point cloud in world frame."""

    rgb: npt.NDArray[np.uint8]  # (H, W, 3)
    depth: FloatArray  # (H, W) metres along the optical axis, 0 where nothing was hit
    segmentation: npt.NDArray[np.int32]  # (H, W) actor id per pixel, 0 for background
    intrinsics: FloatArray  # (3, 3) OpenCV: pixel (v, u) has its centre at image point (u, v)
    extrinsics: FloatArray  # (4, 4) camera-to-world pose (OpenCV convention)
    target_id: int = 0  # segmentation id of the target object, 0 when unknown
    #: What the simulator knows of the episode, for oracle stages and evaluation; None from a
    #: real camera.
    truth: Truth | None = None

    def point_cloud(self, mask: npt.NDArray[np.bool_] | None = None) -> FloatArray:
        """Back-project the valid depth pixels (optionally under ``mask``) to world points."""
        valid = self.depth > 0
        if mask is not None:
            valid &= mask
        v, u = np.nonzero(valid)
        z = self.depth[v, u]
        fx, fy = self.intrinsics[0, 0], self.intrinsics[1, 1]
        cx, cy = self.intrinsics[0, 2], self.intrinsics[1, 2]
        cam = np.stack([(u - cx) * z / fx, (v - cy) * z / fy, z, np.ones_like(z)], axis=1)
        return (cam @ self.extrinsics.T)[:, :3]


@dataclass(frozen=True)
class Labels:
    """``imageToLabels`` output: a score per value of every attribute (the paper's binary vector
    with scores).  ``scores["shape"]["cylinder"] == 0.9`` and so on."""

    scores: Mapping[str, Mapping[str, float]]

    def best(self, attribute: str) -> str:
        """The highest-scoring value of ``attribute``."""
        values = self.scores[attribute]
        return max(values, key=values.__getitem__)

    def top(self) -> dict[str, str]:
        """The highest-scoring value of every attribute."""
        return {attribute: self.best(attribute) for attribute in self.scores}

    @classmethod
    def certain(cls, values: Mapping[str, str]) -> Labels:
        """Labels that give score 1 to one known value per attribute (oracle perception)."""
        return cls({attribute: {value: 1.0} for attribute, value in values.items()})


@dataclass(frozen=True)
class Region:
    """One grasp patch: its region label (1-3), its points, and its dominant plane."""

    label: int
    points: FloatArray  # (N, 3)
    normal: FloatArray | None = None  # unit normal of the patch's dominant plane
    centroid: FloatArray | None = None


@dataclass(frozen=True)
class Regions:
    """``regionsFromCloud`` output: the object's grasp patches, by region label.

    ``object_points`` are the target's observed points the patches were cut from (world) and
    ``support_z`` the height of the surface it rests on, when the stage found them."""

    regions: Mapping[int, Region]
    object_points: FloatArray | None = None
    support_z: float | None = None

    @property
    def labels(self) -> tuple[int, ...]:
        return tuple(sorted(self.regions))


@dataclass(frozen=True)
class GraspAffordance:
    """The GA_r distribution: the probability of every (affordance, grasp region) pair.

    ``p[i, j]`` is P(hasAffordance(x, affordances[i]) ^ graspRegion(x, regions[j]) | evidence)
    and ``p_affordance[i]`` is P(hasAffordance(x, affordances[i]) | evidence).  Entries lie in
    [0, 1]; they need not sum to one where a reasoner lets an object afford several things.
    """

    affordances: tuple[str, ...]
    regions: tuple[int, ...]
    p: FloatArray  # (len(affordances), len(regions)) joint probabilities
    p_affordance: FloatArray  # (len(affordances),) marginal P(hasAffordance(x, a) | evidence)
    explanation: tuple[tuple[str, float], ...] = ()  # (formula, contribution), most first

    def __post_init__(self) -> None:
        shape = (len(self.affordances), len(self.regions))
        if self.p.shape != shape or self.p_affordance.shape != shape[:1]:
            raise ValueError(
                f"GraspAffordance arrays have shapes {self.p.shape} and "
                f"{self.p_affordance.shape}, expected {shape} and {shape[:1]}"
            )

    def affordance_marginals(self) -> dict[str, float]:
        """P(affordance) for every affordance."""
        return {a: float(q) for a, q in zip(self.affordances, self.p_affordance, strict=True)}

    def ranked(self) -> list[tuple[str, int, float]]:
        """All (affordance, region, p) triples, most probable first."""
        triples = [
            (a, r, float(self.p[i, j]))
            for i, a in enumerate(self.affordances)
            for j, r in enumerate(self.regions)
        ]
        return sorted(triples, key=lambda t: (-t[2], t[0], t[1]))


@dataclass(frozen=True)
class Selection:
    """``selectGrasp`` output: the chosen affordance and region, with its probability."""

    affordance: str
    region: int
    probability: float
    requested: bool  # whether the affordance was requested by the task


@dataclass(frozen=True)
class GripperPose:
    """``extractGraspPose`` output: an end-effector pose in world coordinates.

    ``rotation`` columns are the gripper's approach axis (x, towards the object), closing axis
    (y, across the patch's narrow width) and their cross product (z).
    """

    position: FloatArray  # (3,) grasp point (the patch centroid nu_C, corrected for depth)
    rotation: FloatArray  # (3, 3) orientation gamma
    pre_grasp_offset: float = 0.10  # metres back along the approach axis
    width: float = 0.0  # patch width across the closing axis, metres
    region: int | None = None  # the grasp region this pose is meant to hold

    @property
    def approach(self) -> FloatArray:
        return self.rotation[:, 0]

    def as_dict(self) -> dict[str, Any]:
        return {
            "position": [float(v) for v in self.position],
            "rotation": [[float(v) for v in row] for row in self.rotation],
            "pre_grasp_offset": self.pre_grasp_offset,
            "width": self.width,
            "region": self.region,
        }


@dataclass(frozen=True)
class Gripper:
    """What a grasp-pose stage needs to know about the robot's parallel gripper.

    ``max_opening_m``: the widest object the pads straddle; the closed fingertips reach
    ``tip_reach_m - tip_reach_k * width**2`` past the tool point along the approach (a PR2's
    fingers swing forward as they close); each pad spans ``pad_half_width_m`` either side of
    the closing plane and ``pad_length_m`` back from the tool point.  Grasps are approached from
    ``approach_xy`` (world x, y: the arm's shoulder or the robot's base)."""

    max_opening_m: float
    tip_reach_m: float
    tip_reach_k: float = 0.0
    pad_half_width_m: float = 0.011
    pad_length_m: float = 0.02
    approach_xy: tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True)
class GraspScene:
    """What ``extractGraspPose`` is given besides the chosen patch and the frame: every patch
    ``regionsFromCloud`` found (with the object's points and support height) and the gripper."""

    regions: Regions
    gripper: Gripper


@dataclass(frozen=True)
class ExecutionResult:
    """``sendToRobot`` output: whether the grasp worked, why not, and what was measured.

    ``extra["moved"]`` is False when the robot refused the pose without moving (planning found
    it unreachable or colliding), so another pose can be tried at once."""

    success: bool
    reason: str  # "ok", "unreachable", "collision", "slipped", "missed", "unstable", ...
    lift_height_m: float = 0.0
    contact_points: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    contact_region: int | None = None
    timings_s: Mapping[str, float] = field(default_factory=dict)
    extra: Mapping[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {
            "success": self.success,
            "reason": self.reason,
            "lift_height_m": self.lift_height_m,
            "contact_points": self.contact_points.tolist(),
            "contact_region": self.contact_region,
            "timings_s": dict(self.timings_s),
            **dict(self.extra),
        }


@dataclass(frozen=True)
class World:
    """One labelled world (a questionnaire answer): attribute values, affordance, region.

    ``values`` maps an attribute name (see :data:`ATTRIBUTES`) to its value; ``affordance`` and
    ``region`` are the answer.  Regions are kept as the dataset's strings, since the authors'
    data holds a few noisy values such as ``"3-2"``.
    """

    values: Mapping[str, str]
    affordance: str
    region: str

    def signature(self) -> tuple[str, str, str, str]:
        """The object signature used to split worlds: shape, material, texture, category."""
        v = self.values
        return (v["shape"], v["material"], v["texture"], v["category"])
