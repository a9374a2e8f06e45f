"""``perception=cnn``: a small ResNet-style CNN, trained from scratch on rendered scenes.

Two inputs share one residual trunk: the target object's crop (the segmentation mask's
bounding box, or that of the target found in the point cloud, squared, enlarged by 20 %,
resized to ``CROP``), which feeds the shape, material,
texture and category heads, and the whole image (resized to ``SCENE``), which feeds the
location head.  Output: the softmax score of every value of every attribute, in the
catalogue's vocabulary (the paper's binary vector with scores).

Weights are a ``state_dict`` loaded with ``torch.load(weights_only=True)``; the JSON model card
beside them records the data seed, classes, sizes and held-out accuracy.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt
import torch
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException
from torch import nn

from graspaff.catalogue import VOCABULARY
from graspaff.registry import ConfigError
from graspaff.types import CameraFrame, Labels, NoResult
from graspaff_perception.cnn_config import CnnConfig
from graspaff_perception.frames import check_frame, mask_pixels
from graspaff_perception.manifest import check_model_file
from graspaff_perception.patches import PatchesConfig
from graspaff_perception.patches.segment import segment_target

STAGE = "imageToLabels"
CROP = 96  # stored crop side (datasets keep this size)
SCENE = (64, 48)  # stored scene image (W, H)
NET_CROP = 64  # what the network sees: stored crops scaled down by prepare() (96 px scored lower)
NET_SCENE = (48, 36)
OBJECT_HEADS = ("shape", "material", "texture", "category")
HEADS = (*OBJECT_HEADS, "location")
MODEL_DIR = Path(__file__).resolve().parent / "models"
DEFAULT_WEIGHTS = MODEL_DIR / "cnn.pt"


class Block(nn.Module):
    def __init__(self, cin: int, cout: int, stride: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(cout)
        self.skip: nn.Module = nn.Identity()
        if stride != 1 or cin != cout:
            self.skip = nn.Sequential(
                nn.Conv2d(cin, cout, 1, stride, bias=False), nn.BatchNorm2d(cout)
            )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = torch.relu(self.bn1(self.conv1(x)))
        y = self.bn2(self.conv2(y))
        return torch.relu(y + self.skip(x))


class Trunk(nn.Module):
    def __init__(self, width: int = 24) -> None:
        super().__init__()
        w = width
        self.stem = nn.Sequential(
            nn.Conv2d(3, w, 5, 2, 2, bias=False), nn.BatchNorm2d(w), nn.ReLU()
        )
        self.layers = nn.Sequential(
            Block(w, 2 * w, 2), Block(2 * w, 4 * w, 2), Block(4 * w, 4 * w, 2)
        )
        self.out_dim = 4 * w

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.flatten(nn.functional.adaptive_avg_pool2d(self.layers(self.stem(x)), 1), 1)


class AttributeNet(nn.Module):
    """One trunk for the object crop, a small one for the whole image.

    ``n_objects > 0`` adds an auxiliary head over the catalogue's object classes: trained with
    the others (the class decides most of shape and category), not a stage output.
    """

    def __init__(self, width: int = 16, n_objects: int = 0) -> None:
        super().__init__()
        self.trunk = Trunk(width)
        self.scene_trunk = Trunk(width // 2)
        d = self.trunk.out_dim
        self.heads = nn.ModuleDict({a: nn.Linear(d, len(VOCABULARY[a])) for a in OBJECT_HEADS})
        if n_objects:
            self.heads["object"] = nn.Linear(d, n_objects)
        self.location = nn.Linear(self.scene_trunk.out_dim, len(VOCABULARY["location"]))
        self.dropout = nn.Dropout(0.2)

    def forward(self, crop: torch.Tensor, scene: torch.Tensor) -> dict[str, torch.Tensor]:
        f = self.dropout(self.trunk(crop))
        out = {a: head(f) for a, head in self.heads.items()}
        out["location"] = self.location(self.dropout(self.scene_trunk(scene)))
        return out

    def scores(
        self, crop: torch.Tensor, scene: torch.Tensor, flip: bool = False
    ) -> dict[str, torch.Tensor]:
        """Softmax per head; with ``flip`` averaged over the crop and its mirror image."""
        out = {a: torch.softmax(v, dim=1) for a, v in self(crop, scene).items()}
        if flip:
            mirror = self(crop.flip(3), scene)
            out = {a: (v + torch.softmax(mirror[a], dim=1)) / 2 for a, v in out.items()}
        return out


# -- pre-processing -------------------------------------------------------------------------


def crop_box(mask: npt.NDArray[np.bool_], margin: float = 0.2) -> tuple[int, int, int, int] | None:
    """Square box ``(x0, y0, x1, y1)`` around the mask, enlarged by ``margin``; None if empty."""
    return pixel_box(*mask_pixels(mask), margin)


def pixel_box(
    v: npt.NDArray[np.int64], u: npt.NDArray[np.int64], margin: float = 0.2
) -> tuple[int, int, int, int] | None:
    """:func:`crop_box` of the pixels at rows ``v`` and columns ``u``."""
    if len(v) == 0:
        return None
    cx, cy = (u.min() + u.max()) / 2, (v.min() + v.max()) / 2
    side = max(u.max() - u.min(), v.max() - v.min()) * (1 + margin) + 4
    x0, y0 = int(np.round(cx - side / 2)), int(np.round(cy - side / 2))
    return x0, y0, x0 + int(np.round(side)), y0 + int(np.round(side))


def crop_image(rgb: npt.NDArray[np.uint8], box: tuple[int, int, int, int]) -> npt.NDArray[np.uint8]:
    x0, y0, x1, y1 = box
    h, w = rgb.shape[:2]
    pad = max(0, -x0, -y0, x1 - w, y1 - h)
    if pad:
        rgb = np.asarray(
            cv2.copyMakeBorder(rgb, pad, pad, pad, pad, cv2.BORDER_REPLICATE), np.uint8
        )
        x0, y0, x1, y1 = x0 + pad, y0 + pad, x1 + pad, y1 + pad
    return np.asarray(
        cv2.resize(rgb[y0:y1, x0:x1], (CROP, CROP), interpolation=cv2.INTER_AREA), np.uint8
    )


def scene_image(rgb: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
    return np.asarray(cv2.resize(rgb, SCENE, interpolation=cv2.INTER_AREA), np.uint8)


def object_crop(
    frame: CameraFrame,
    mask_fallback: str = "centre",
    use_sim_mask: bool = True,
    segmentation: PatchesConfig | None = None,
) -> npt.NDArray[np.uint8] | None:
    """The target's crop: from the segmentation mask (with ``use_sim_mask`` and a target in
    it), else by ``mask_fallback``: ``cloud``, around the target's pixels found in the point
    cloud (``regions=patches``'s segmentation without the mask, with ``segmentation``'s
    parameters, by default its defaults); ``centre``, a centred box (the head looks at the
    target); ``none``, no crop."""
    box = None
    if use_sim_mask and frame.target_id:
        box = crop_box(np.asarray(frame.segmentation) == frame.target_id)
    if box is None and mask_fallback == "cloud":
        seg = PatchesConfig() if segmentation is None else segmentation
        found = segment_target(
            frame, dataclasses.replace(seg.segment, use_sim_mask=False), seg.seed
        )
        if isinstance(found, NoResult):
            return None
        box = pixel_box(found.pixels[:, 0], found.pixels[:, 1])
    if box is None and mask_fallback == "centre":
        h, w = frame.rgb.shape[:2]
        s = min(h, w) // 3
        box = (w // 2 - s // 2, h // 2 - s // 2, w // 2 + s // 2, h // 2 + s // 2)
    return None if box is None else crop_image(np.asarray(frame.rgb), box)


def prepare(
    crops: npt.NDArray[np.uint8], scenes: npt.NDArray[np.uint8], net_crop: int = NET_CROP
) -> tuple[torch.Tensor, torch.Tensor]:
    """Stored crops and scene images → the network's input tensors."""
    c = crops
    if crops.shape[1] != net_crop:
        c = np.stack(
            [cv2.resize(x, (net_crop, net_crop), interpolation=cv2.INTER_AREA) for x in crops]
        )
    s = np.stack([cv2.resize(x, NET_SCENE, interpolation=cv2.INTER_AREA) for x in scenes])
    return to_tensor(c), to_tensor(s)


def to_tensor(images: npt.NDArray[np.uint8]) -> torch.Tensor:
    """(N, H, W, 3) uint8 → (N, 3, H, W) float in [-1, 1]."""
    x = torch.from_numpy(np.ascontiguousarray(images)).permute(0, 3, 1, 2).float()
    return x / 127.5 - 1.0


# -- the stage ------------------------------------------------------------------------------


def cloud_segmentation(values: dict[str, Any]) -> PatchesConfig:
    """``perception.segmentation`` as the :class:`PatchesConfig` the cloud crop segments with:
    a ``patches`` regions config, fields and types checked; anything named otherwise (the
    oracle's regions have no segmentation) gives the defaults."""
    if values.get("name", "patches") != "patches":
        return PatchesConfig()
    try:
        merged = OmegaConf.merge(
            OmegaConf.structured(PatchesConfig),
            {k: v for k, v in values.items() if k != "name"},
        )
    except OmegaConfBaseException as exc:
        key = f".{exc.full_key}" if getattr(exc, "full_key", None) else ""
        raise ConfigError(
            f"perception.segmentation{key}: {str(exc).splitlines()[0]} "
            "(expected regions=patches fields)"
        ) from None
    got = OmegaConf.to_object(merged)
    assert isinstance(got, PatchesConfig)
    return got


def load_model(path: Path, width: int = 16) -> tuple[AttributeNet, dict[str, Any]]:
    """The weights and their model card (which gives the width, aux classes and input size)."""
    card_path = path.with_suffix(".json")
    card = json.loads(card_path.read_text()) if card_path.exists() else {}
    n_objects = len(card.get("classes", {}).get("object", []))
    model = AttributeNet(int(card.get("width", width)), n_objects)
    model.load_state_dict(torch.load(path, map_location="cpu", weights_only=True))
    model.eval()
    return model, card


FALLBACKS = ("cloud", "centre", "none")


class CnnPerception:
    def __init__(self, config: CnnConfig) -> None:
        if config.mask_fallback not in FALLBACKS:
            raise ConfigError(
                f"perception.mask_fallback must be one of {', '.join(FALLBACKS)}, "
                f"got {config.mask_fallback!r}"
            )
        self.config = config
        self.simulator_truth: tuple[str, ...] = ("segmentation",) if config.use_sim_mask else ()
        self.segmentation = cloud_segmentation(config.segmentation)
        path = Path(config.weights) if config.weights else DEFAULT_WEIGHTS
        self.model: AttributeNet | None = None
        self.card: dict[str, Any] = {}
        self.error = ""
        if not path.exists():
            self.error = f"no CNN weights at {path}; run `graspaff task=train_perception`"
            return
        try:
            check_model_file(path)
            check_model_file(path.with_suffix(".json"))
            self.model, self.card = load_model(path, config.width)
        except Exception as exc:  # changed, unreadable weights or card, another architecture
            self.error = f"unusable CNN weights {path}: {type(exc).__name__}: {exc}"

    def __call__(self, frame: CameraFrame) -> Labels | NoResult:
        return self._labels(frame)

    def _labels(self, frame: CameraFrame) -> Labels | NoResult:
        bad = check_frame(frame, STAGE, need_depth=False)
        if bad is not None:
            return bad
        if self.model is None:
            return NoResult(STAGE, "no model", self.error)
        crop = object_crop(
            frame, self.config.mask_fallback, self.config.use_sim_mask, self.segmentation
        )
        if crop is None:
            why = "no target in the point cloud" if self.config.mask_fallback == "cloud" else ""
            return NoResult(STAGE, "no object found", why or "no target pixels in the mask")
        probs = self.predict(crop[None], scene_image(np.asarray(frame.rgb))[None])
        return Labels(
            {
                a: {v: float(p) for v, p in zip(VOCABULARY[a], probs[a][0], strict=True)}
                for a in HEADS
            }
        )

    def predict(
        self, crops: npt.NDArray[np.uint8], scenes: npt.NDArray[np.uint8]
    ) -> dict[str, np.ndarray]:
        assert self.model is not None
        if torch.get_num_threads() != self.config.threads:
            torch.set_num_threads(self.config.threads)
        net_crop = int(self.card.get("input", {}).get("crop_net", NET_CROP))
        with torch.inference_mode():
            out = self.model.scores(*prepare(crops, scenes, net_crop), flip=self.config.flip)
        return {a: v.numpy() for a, v in out.items()}
