"""``perception=cnn``'s settings, apart from the network so that choosing or checking them does
not import torch."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass
class CnnConfig:
    weights: str = ""  # state_dict file; empty: the shipped models/cnn.pt
    width: int = 16
    threads: int = 2  # torch intra-op threads at inference
    use_sim_mask: bool = False  # crop around the target's pixels in the simulator's
    # segmentation mask (an oracle setting: a real camera has no such mask)
    mask_fallback: str = "cloud"  # without the mask (or no target in it): cloud (the target
    # found in the point cloud) | centre (a centred box) | none (no result)
    flip: bool = False  # average the scores over the crop and its mirror image
    segmentation: dict[str, Any] = field(default_factory=dict)  # the cloud crop's
    # segmentation: a regions=patches config, of which the crop reads `segment` and `seed`
    # (``${regions}`` in experiment=no_mask, so a tuned regions.segment.* reaches the crop);
    # its fields are checked; empty, or another regions implementation's config: the patches
    # defaults
