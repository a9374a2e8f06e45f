"""The built-in implementations, registered as a plugin like any third-party one."""

from __future__ import annotations

from graspaff.hookspecs import Register, hookimpl
from graspaff.select import BestConfig, BestRegion
from graspaff.tasks.listing import ListConfig, ListTask


@hookimpl
def register_select_grasp(register: Register) -> None:
    register("best", BestRegion, BestConfig)


@hookimpl
def register_tasks(register: Register) -> None:
    register("list", ListTask, ListConfig)
