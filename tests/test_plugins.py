from __future__ import annotations

from dataclasses import dataclass

import pluggy
import pytest

from graspaff.hookspecs import Register, hookimpl
from graspaff.plugins import get_plugin_manager, load_registries
from graspaff.registry import ConfigError, GraspaffError, UnknownImplementation


@dataclass
class EchoConfig:
    greeting: str = "hello"
    times: int = 1


class ThirdParty:
    """A plugin object, as a third-party package's module would be."""

    @hookimpl
    def register_select_grasp(self, register: Register) -> None:
        register("echo", lambda cfg: (cfg.greeting, cfg.times), EchoConfig)


def test_builtins_load_through_entry_points() -> None:
    registries = load_registries()
    assert "best" in registries["select"]
    assert registries["select"].get("best").plugin == "builtin"


def test_third_party_plugin_registers_and_builds_from_config() -> None:
    registries = load_registries(get_plugin_manager([ThirdParty()]))
    assert registries["select"].build({"name": "echo", "times": 3}) == ("hello", 3)
    assert registries["select"].build("echo") == ("hello", 1)


def test_unknown_name_lists_available() -> None:
    registries = load_registries(get_plugin_manager([ThirdParty()]))
    with pytest.raises(UnknownImplementation, match=r"unknown select 'ech'; available: best, echo"):
        registries["select"].build({"name": "ech"})


def test_config_typo_and_wrong_type_fail_with_the_field() -> None:
    registries = load_registries(get_plugin_manager([ThirdParty()]))
    with pytest.raises(ConfigError, match=r"greting.*its fields are: greeting, times"):
        registries["select"].build({"name": "echo", "greting": "hi"})
    with pytest.raises(ConfigError, match="times"):
        registries["select"].build({"name": "echo", "times": "many"})


def test_same_name_from_two_plugins_is_an_error() -> None:
    class Clash:
        @hookimpl
        def register_select_grasp(self, register: Register) -> None:
            register("best", lambda cfg: None, EchoConfig)

    with pytest.raises(GraspaffError, match="registered twice"):
        load_registries(get_plugin_manager([Clash()]))


def test_misspelt_hook_is_caught_by_check_pending() -> None:
    class Misspelt:
        @hookimpl
        def register_reasoners(self, register: Register) -> None:
            del register

    with pytest.raises(pluggy.PluginValidationError):
        get_plugin_manager([Misspelt()])


def test_a_plugin_that_fails_to_import_is_named(monkeypatch: pytest.MonkeyPatch) -> None:
    import importlib.metadata

    broken = importlib.metadata.EntryPoint("broken", "graspaff_no_such_module", "graspaff")
    real = importlib.metadata.entry_points

    def entry_points(**kwargs: str) -> object:
        found = list(real(**kwargs))
        return [*found, broken] if kwargs.get("group") == "graspaff" else found

    monkeypatch.setattr(importlib.metadata, "entry_points", entry_points)
    with pytest.raises(
        GraspaffError, match=r"plugin 'broken' .*graspaff_no_such_module.* failed to load"
    ):
        get_plugin_manager()
