"""The ``regions=patches`` settings: one section per job of the stage."""

from __future__ import annotations

from dataclasses import dataclass, field

STAGE = "regionsFromCloud"  # the stage, as its NoResults name it


@dataclass
class SegmentConfig:
    """Finding the target's points in the cloud (:mod:`.segment`)."""

    use_sim_mask: bool = False  # take the target's pixels from the simulator's segmentation
    # mask (an oracle setting: a real camera has none); else find the target in the cloud
    support_threshold_m: float = 0.006  # RANSAC inlier band of the support plane
    support_refit_m: float = 0.0015  # the plane refitted to the points this near it (the
    # band's object bottoms tilt a fit to the whole band)
    max_support_tilt_deg: float = 20.0  # the support plane's normal within this of up
    object_lift_m: float = 0.002  # clusters: the points this far above the support
    cluster_radius_m: float = 0.016  # Euclidean clusters: neighbours this near are one cluster
    cluster_voxel_m: float = 0.004  # the points are clustered on a voxel grid this fine
    min_cluster_points: int = 30  # smaller clusters (voxel points) are specks, not objects
    group_gap_m: float = 0.04  # clusters this near in 3-D and touching in the image are one
    # object's parts seen across a depth step (an arm in front of a body, a brush's bristles)
    coarse_stride: int = 2  # plane and clusters on every n-th pixel (row and column)
    fine_lift_m: float = 0.0001  # full-resolution target points: this far above the support
    # (both lifts are raised to four times the support's measured roughness where it is more)
    mixed_step_m: float = 0.01  # pixels of in-between depth (this far from their nearest and
    # farthest neighbours') touching the object join it, as the mask gives them (0: off)
    max_object_m: float = 0.45  # a cluster with a longer box diagonal is furniture
    max_range_m: float = 2.5  # points farther from the camera are left out
    min_object_points: int = 40  # a target with fewer points is no object found


@dataclass
class DecomposeConfig:
    """Splitting the target's points into patches (:mod:`.decompose`)."""

    max_points: int = 1500  # the target's points down-sampled to at most this many a draw
    knn: int = 8  # neighbours of a point in the patch graph
    n_seeds: int = 4  # patches of the first split
    max_patch_m: float = 0.015  # a new patch with a wider box is split in two again
    max_depth: int = 6  # levels of splits at most
    delta: float = 0.7  # weight of geodesic vs angular distance (Katz & Tal's δ)
    edge_on_outward: bool = True  # a near-horizontal normal seen edge-on points away from the
    # object's vertical axis (the viewpoint cannot orient it), not towards the camera
    min_patch_points: int = 6  # a patch is split only with twice this many points; a region
    # the refiner gave this many keeps them where the context model would leave it fewer


@dataclass
class FeaturesConfig:
    """The object's canonical frame and extents that the features read (:mod:`.features`)."""

    trim_end_bumps: bool = True  # the object's extents along u leave out points standing out
    # of a straight end (a bumpy texture's bumps; :func:`end_bumps`), and its frame is
    # refitted without them
    end_bump_min_m: float = 0.0025  # ... when the farthest stands this far out of the end


@dataclass
class ModelsConfig:
    """The learned region models and how their probabilities are combined (:mod:`.models`)."""

    model: str = ""  # SVM file (.npz); empty: the shipped models/regions_svm.npz
    refine: bool = True  # point-wise labels from the refiner (else every point takes its patch's)
    refiner: str = ""  # refiner file (.npz); empty: the shipped models/regions_refine.npz
    context: bool = True  # re-label the points the refiner was unsure of from their
    # neighbours' probabilities
    context_model: str = ""  # its file (.npz); empty: the shipped models/regions_context.npz
    more_sets: list[str] = field(default_factory=lambda: ["regions_seed1000"])  # folders of
    # further model sets, each the three files above as `task=train_perception
    # task.output=DIR` writes them (a bare name: a folder of the package's models/); the draws
    # are dealt to the sets in turn, the files above first ([]: those files alone)
    context_below: float = 0.999  # "unsure": the refiner's largest probability is under this
    draws: int = 2  # the labellers' probabilities are averaged over this many down-samplings
    # of the points (seeds seed, seed + 1, ...), each decomposed and scored on its own, draw k
    # by model set k mod the number of sets (so at least one draw a set)


@dataclass
class CleanupConfig:
    """The point labels' clean-up and the regions reported from them (:mod:`.cleanup`)."""

    smooth_k: int = 0  # k-NN majority vote on the labels at full resolution (0: off; the
    # refiner's labels need none, a vote erases thin regions)
    clean_components: bool = True  # a region keeps its largest connected piece; strays join
    # the neighbouring region
    component_radius_m: float = 0.006  # neighbourhood radius of those pieces
    component_min_share: float = 0.5  # pieces under this share of the largest are strays,
    component_max_stray: float = 0.05  # if also under this share of all the object's points
    component_max_confidence: float = 0.7  # and the models' mean probability is at most this
    # (0.8 was chosen for one model set; with two, 0.7 scores lower d_h: docs/perception.md)
    component_min_main: int = 12  # a region whose largest piece is smaller keeps all its pieces
    # (a thin band seen edge-on is specks, none of them its main piece)
    region_min_share: float = 0.03  # a whole region under this share of the points is a stray
    region_min_confidence: float = 0.6  # if the refiner's mean probability is under this
    fill_islands: bool = True  # a small piece that other regions ring in the image at its own
    # depth (no background, no depth step around it) takes their label, however sure
    island_ring_px: int = 2  # width of the ring of pixels looked at around a piece
    island_far_m: float = 0.03  # a blob (a 2 x 2 pixel block or more) this far from its
    # region's largest piece is an island even at the silhouette (inf: never)
    snap_planes: bool = True  # where a plane separates two regions' points near their
    # boundary but for a few, those few take the plane's side (a curved boundary: left alone)
    snap_radius_m: float = 0.004  # two regions meet where their points are this close
    snap_band_m: float = 0.015  # the plane is fitted to the two regions' points this near
    # where they meet
    snap_min_agree: float = 0.95  # the share of those points the plane must put on their side
    snap_margin_m: float = 0.0005  # points nearer the plane than this keep their label (a
    # part's face in the cut's plane: a step where a taller part meets a lower one)
    min_region_points: int = 3  # a region is reported from this many points (its plane needs
    # 3; the d_h metric scores a region it finds against however few true points there are)


@dataclass
class PatchesConfig:
    """The target's grasp patches from the scene point cloud, one section per job."""

    segment: SegmentConfig = field(default_factory=SegmentConfig)
    decompose: DecomposeConfig = field(default_factory=DecomposeConfig)
    features: FeaturesConfig = field(default_factory=FeaturesConfig)
    models: ModelsConfig = field(default_factory=ModelsConfig)
    cleanup: CleanupConfig = field(default_factory=CleanupConfig)
    seed: int = 0  # of the support's RANSAC and of draw k's down-sampling and k-means (seed + k)
