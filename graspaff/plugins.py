"""Building the plugin manager and collecting what every plugin registers."""

from __future__ import annotations

import importlib.metadata
from collections.abc import Callable, Iterable
from typing import Any

import pluggy

from graspaff import hookspecs
from graspaff.registry import GraspaffError, Registries, Registry


def get_plugin_manager(
    extra: Iterable[object] = (), *, entry_points: bool = True
) -> pluggy.PluginManager:
    """A fresh plugin manager with graspaff's hookspecs and every installed plugin.

    Plugins are found through the ``graspaff`` entry-point group (the built-ins too);
    ``extra`` plugin objects (modules or instances) are registered after them, which is how
    tests add one without installing it.
    """
    pm = pluggy.PluginManager(hookspecs.PROJECT)
    pm.add_hookspecs(hookspecs.GraspaffSpec)
    if entry_points:
        for ep in importlib.metadata.entry_points(group=hookspecs.PROJECT):
            if pm.get_plugin(ep.name) is not None:
                continue
            try:
                plugin = ep.load()
            except Exception as exc:  # a broken plugin names itself, not just its traceback
                raise GraspaffError(
                    f"plugin {ep.name!r} ({ep.value}) failed to load: {type(exc).__name__}: {exc}"
                ) from exc
            pm.register(plugin, name=ep.name)
    for plugin in extra:
        pm.register(plugin)
    pm.check_pending()
    return pm


def load_registries(pm: pluggy.PluginManager | None = None) -> Registries:
    """Call every ``register_*`` hook and gather the implementations by kind."""
    pm = pm if pm is not None else get_plugin_manager()
    registries = Registries()
    for suffix, kind in hookspecs.STAGE_HOOKS.items():
        registry: Registry[Any] = Registry(kind)
        hook = getattr(pm.hook, f"register_{suffix}")
        for impl in hook.get_hookimpls():
            plugin_name = pm.get_name(impl.plugin) or repr(impl.plugin)
            impl.function(register=_registrar(registry, plugin_name))
        registries.kinds[kind] = registry
    return registries


def _registrar(
    registry: Registry[Any], plugin: str
) -> Callable[[str, Callable[[Any], Any], type], None]:
    def register(name: str, factory: Callable[[Any], Any], config: type) -> None:
        registry.register(name, factory, config, plugin=plugin)

    return register
