"""``task=list``: the registered implementations of every kind, and the plugin of each."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from omegaconf import DictConfig
from rich.table import Table

from graspaff.registry import RunContext


@dataclass
class ListConfig:
    pass


class ListTask:
    def __init__(self, config: ListConfig) -> None:
        self.config = config

    def __call__(self, cfg: DictConfig, ctx: RunContext) -> dict[str, Any]:
        table = Table(title="graspaff implementations")
        for column in ("kind", "name", "plugin"):
            table.add_column(column, overflow="fold")
        listing: dict[str, list[str]] = {}
        for kind, registry in ctx.registries.kinds.items():
            listing[kind] = registry.names()
            for impl in registry:
                table.add_row(kind, impl.name, impl.plugin)
        if ctx.console is not None:
            ctx.console.print(table)
        return listing
