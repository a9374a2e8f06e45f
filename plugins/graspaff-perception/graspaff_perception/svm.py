"""An RBF support-vector classifier trained with scikit-learn and stored without pickles.

One binary ``SVC`` per class (one-vs-rest) on standardised features; the file (``.npz``) holds
the scaler, each machine's support vectors, dual coefficients and intercept, and gamma, and
prediction is plain numpy: ``f_c(x) = Σ_i α_ci K(s_ci, x) + b_c``, label ``argmax_c f_c``.
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from graspaff.types import FloatArray


@dataclass(frozen=True)
class RbfSvm:
    classes: npt.NDArray[np.int64]
    mean: FloatArray
    scale: FloatArray
    gamma: float
    support: tuple[FloatArray, ...]  # per class (n_sv, d), standardised
    dual: tuple[FloatArray, ...]  # per class (n_sv,)
    intercept: FloatArray  # per class

    def decision(self, x: FloatArray) -> FloatArray:
        """(N, n_classes) one-vs-rest decision values."""
        z = (np.asarray(x, dtype=np.float64) - self.mean) / self.scale
        out = np.empty((len(z), len(self.classes)))
        zz = (z * z).sum(axis=1)
        for c, (s, a) in enumerate(zip(self.support, self.dual, strict=True)):
            d2 = zz[:, None] + (s * s).sum(axis=1)[None, :] - 2.0 * z @ s.T
            out[:, c] = np.exp(-self.gamma * np.maximum(d2, 0.0)) @ a + self.intercept[c]
        return out

    def predict(self, x: FloatArray) -> npt.NDArray[np.int64]:
        return self.classes[np.argmax(self.decision(x), axis=1)]

    # -- persistence -------------------------------------------------------------------------
    def save(self, path: Path, meta: dict | None = None) -> None:
        arrays: dict[str, np.ndarray] = {
            "classes": self.classes,
            "mean": self.mean,
            "scale": self.scale,
            "gamma": np.array([self.gamma]),
            "intercept": self.intercept,
            "meta": np.frombuffer(json.dumps(meta or {}).encode(), dtype=np.uint8),
        }
        for c in range(len(self.classes)):
            arrays[f"support_{c}"] = self.support[c]
            arrays[f"dual_{c}"] = self.dual[c]
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)  # type: ignore[arg-type]
        atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load(cls, path: Path) -> tuple[RbfSvm, dict]:
        with np.load(path, allow_pickle=False) as f:
            n = len(f["classes"])
            model = cls(
                classes=f["classes"].astype(np.int64),
                mean=f["mean"],
                scale=f["scale"],
                gamma=float(f["gamma"][0]),
                support=tuple(f[f"support_{c}"] for c in range(n)),
                dual=tuple(f[f"dual_{c}"] for c in range(n)),
                intercept=f["intercept"],
            )
            meta = json.loads(bytes(f["meta"]).decode() or "{}")
        return model, meta


def fit_rbf_svm(
    x: FloatArray,
    y: npt.NDArray[np.int64],
    *,
    c: float = 10.0,
    gamma: float | None = None,
    class_weight: str | None = "balanced",
) -> RbfSvm:
    from sklearn.svm import SVC

    mean = x.mean(axis=0)
    scale = x.std(axis=0)
    scale[scale < 1e-9] = 1.0
    z = (x - mean) / scale
    g = float(gamma) if gamma is not None else 1.0 / z.shape[1]
    classes = np.unique(y)
    support, dual, intercept = [], [], []
    for k in classes:
        svc = SVC(C=c, kernel="rbf", gamma=g, class_weight=class_weight)
        svc.fit(z, (y == k).astype(int))
        # sklearn's decision_function is positive for the class labelled 1
        support.append(np.asarray(svc.support_vectors_, dtype=np.float64))
        dual.append(np.asarray(svc.dual_coef_[0], dtype=np.float64))
        intercept.append(float(svc.intercept_[0]))
    return RbfSvm(
        classes.astype(np.int64), mean, scale, g, tuple(support), tuple(dual), np.array(intercept)
    )


def atomic_write_bytes(path: Path, data: bytes) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode())
