"""An RBF support-vector classifier trained with scikit-learn and stored without pickles.

One binary ``SVC`` per class (one-vs-rest) on standardised features; the file (``.npz``) holds
the scaler, each machine's support vectors, dual coefficients and intercept, and gamma, and
prediction is plain numpy: ``f_c(x) = Σ_i α_ci K(s_ci, x) + b_c``, label ``argmax_c f_c``.
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import numpy.typing as npt

from graspaff.files import write_atomic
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

    @cached_property
    def _kernel_terms(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The machines' support vectors without repeats (one-vs-rest machines share most),
        as ``2γ·s`` and ``γ·|s|²``, and the dual coefficients as a (n_vectors, n_classes)
        matrix."""
        vectors, where = np.unique(np.vstack(self.support), axis=0, return_inverse=True)
        where = where.ravel()
        dual = np.zeros((len(vectors), len(self.classes)))
        start = 0
        for c, a in enumerate(self.dual):
            np.add.at(dual[:, c], where[start : start + len(a)], a)
            start += len(a)
        return 2.0 * self.gamma * vectors, self.gamma * (vectors * vectors).sum(axis=1), dual

    def decision(self, x: FloatArray) -> FloatArray:
        """(N, n_classes) one-vs-rest decision values.  Every support vector's kernel
        ``exp(-γ|z - s|²) = exp(2γ z·s - γ|s|² - γ|z|²)`` is computed once, in place, whichever
        machines it serves."""
        z = (np.asarray(x, dtype=np.float64) - self.mean) / self.scale
        vectors, sq, dual = self._kernel_terms
        k = z @ vectors.T
        k -= sq
        k -= self.gamma * (z * z).sum(axis=1)[:, None]
        np.minimum(k, 0.0, out=k)  # |z - s|² >= 0 (rounding can make it slightly negative)
        np.exp(k, out=k)
        return k @ dual + self.intercept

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
    write_atomic(path, data)


def atomic_write_text(path: Path, text: str) -> None:
    write_atomic(path, text)
