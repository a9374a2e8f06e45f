"""Hydra callback that combines a multirun's per-job results into one table."""

from __future__ import annotations

from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig


class CombineResults(Callback):
    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        del config, kwargs
