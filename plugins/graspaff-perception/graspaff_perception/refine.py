"""Point-wise refinement of the patch labels (``regions=patches``, ``refine=true``).

The patch SVM labels whole patches, so a patch that straddles two regions puts all its
points on one side of the boundary.  The refiner gives every point of the target its own label
from the point's shape context and the SVM decision values of its patch
(:func:`graspaff_perception.patches.point_features`), with a small multi-layer perceptron.
It is trained with scikit-learn on the same rendered, ground-truth-labelled views as the SVM
and stored as plain arrays (``.npz``, ``allow_pickle=False``), evaluated in numpy.
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from graspaff.types import FloatArray
from graspaff_perception.svm import atomic_write_bytes


@dataclass(frozen=True)
class PointMlp:
    """A ReLU multi-layer perceptron over standardised features (softmax output)."""

    classes: npt.NDArray[np.int64]
    mean: FloatArray
    scale: FloatArray
    weights: tuple[FloatArray, ...]
    biases: tuple[FloatArray, ...]

    def logits(self, x: FloatArray) -> FloatArray:
        h = (np.asarray(x, dtype=np.float64) - self.mean) / self.scale
        for k, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = h @ w + b
            if k < len(self.weights) - 1:
                h = np.maximum(h, 0.0)
        return h

    def probabilities(self, x: FloatArray) -> FloatArray:
        """Softmax over the classes (columns in ``classes`` order)."""
        z = self.logits(x)
        e = np.exp(z - z.max(axis=1, keepdims=True))
        return e / e.sum(axis=1, keepdims=True)

    def predict(self, x: FloatArray) -> npt.NDArray[np.int64]:
        return self.classes[np.argmax(self.logits(x), axis=1)]

    def save(self, path: Path, meta: dict[str, Any] | None = None) -> None:
        arrays: dict[str, np.ndarray] = {
            "classes": self.classes,
            "mean": self.mean,
            "scale": self.scale,
            "meta": np.frombuffer(json.dumps(meta or {}).encode(), dtype=np.uint8),
        }
        for k, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            arrays[f"w_{k}"], arrays[f"b_{k}"] = w, b
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)  # type: ignore[arg-type]
        atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load(cls, path: Path) -> tuple[PointMlp, dict[str, Any]]:
        with np.load(path, allow_pickle=False) as f:
            n = sum(1 for k in f.files if k.startswith("w_"))
            model = cls(
                classes=f["classes"],
                mean=f["mean"],
                scale=f["scale"],
                weights=tuple(f[f"w_{k}"] for k in range(n)),
                biases=tuple(f[f"b_{k}"] for k in range(n)),
            )
            meta = json.loads(bytes(f["meta"]).decode() or "{}")
        return model, meta


def fit_point_mlp(
    x: FloatArray,
    y: npt.NDArray[np.int64],
    hidden: tuple[int, ...] = (128, 128, 64),
    seed: int = 0,
    max_iter: int = 80,
    batch_size: int = 512,
) -> PointMlp:
    """Train with scikit-learn (Adam, early stopping on a 10 % split) and keep the arrays."""
    import warnings

    from sklearn.exceptions import ConvergenceWarning
    from sklearn.neural_network import MLPClassifier

    mean, scale = x.mean(axis=0), x.std(axis=0) + 1e-9
    clf = MLPClassifier(
        hidden,
        alpha=1e-4,
        batch_size=min(batch_size, max(1, len(x) * 9 // 10)),  # early stopping keeps 90 %
        max_iter=max_iter,
        early_stopping=True,
        random_state=seed,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        clf.fit((x - mean) / scale, y)
    return PointMlp(
        classes=np.asarray(clf.classes_, np.int64),
        mean=mean,
        scale=scale,
        weights=tuple(np.asarray(w) for w in clf.coefs_),
        biases=tuple(np.asarray(b) for b in clf.intercepts_),
    )
