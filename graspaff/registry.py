"""Named implementations, collected from plugins, built from checked config nodes."""

from __future__ import annotations

import dataclasses
import difflib
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Generic, TypeVar

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

T = TypeVar("T")


class GraspaffError(Exception):
    """Base of graspaff's own errors: a message meant for the user, no traceback needed."""


class UnknownImplementation(GraspaffError, KeyError):
    """A config names an implementation no plugin registered."""

    def __init__(self, kind: str, name: str, available: list[str]) -> None:
        self.kind, self.name, self.available = kind, name, available
        close = difflib.get_close_matches(str(name), available, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        super().__init__(
            f"unknown {kind} {name!r}; available: {', '.join(available) or '(none registered)'}"
            + hint
        )

    def __str__(self) -> str:
        return str(self.args[0])


class ConfigError(GraspaffError, ValueError):
    """A config node does not fit its implementation's schema."""


@dataclass(frozen=True)
class Implementation(Generic[T]):
    """A registered implementation: its name, its factory, its config schema, its plugin."""

    kind: str
    name: str
    factory: Callable[[Any], T]
    config: type
    plugin: str

    def build(self, node: Mapping[str, Any] | DictConfig | None = None, **overrides: Any) -> T:
        """Check ``node`` (without its ``name`` key) against the schema and build."""
        return self.factory(self.configure(node, **overrides))

    def configure(
        self, node: Mapping[str, Any] | DictConfig | None = None, **overrides: Any
    ) -> Any:
        """The schema dataclass instance for ``node``; a wrong key or type is a ConfigError."""
        values: dict[str, Any] = {}
        if node is not None:
            plain = (
                OmegaConf.to_container(node, resolve=True)
                if isinstance(node, DictConfig)
                else dict(node)
            )
            assert isinstance(plain, dict)
            values = {str(k): v for k, v in plain.items() if k != "name"}
        values.update(overrides)
        if not dataclasses.is_dataclass(self.config):
            raise ConfigError(f"{self.name}: config schema {self.config!r} is not a dataclass")
        try:
            merged = OmegaConf.merge(OmegaConf.structured(self.config), values)
            return OmegaConf.to_object(merged)
        except OmegaConfBaseException as exc:
            fields = ", ".join(f.name for f in dataclasses.fields(self.config)) or "(none)"
            reason = str(exc).splitlines()[0]
            raise ConfigError(
                f"config of {self.kind} {self.name!r}: {reason}; its fields are: {fields}"
            ) from None


class Registry(Generic[T]):
    """The implementations of one kind (reasoner, scene, ...), by name."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._items: dict[str, Implementation[T]] = {}

    def register(
        self, name: str, factory: Callable[[Any], T], config: type, *, plugin: str = "?"
    ) -> None:
        if name in self._items:
            other = self._items[name].plugin
            raise GraspaffError(f"{self.kind} {name!r} is registered twice ({other} and {plugin})")
        self._items[name] = Implementation(self.kind, name, factory, config, plugin)

    def names(self) -> list[str]:
        return sorted(self._items)

    def get(self, name: str) -> Implementation[T]:
        try:
            return self._items[name]
        except KeyError:
            raise UnknownImplementation(self.kind, name, self.names()) from None

    def build(self, node: Mapping[str, Any] | DictConfig | str, **overrides: Any) -> T:
        """Build from a config node with a ``name`` key, or from a bare name."""
        if isinstance(node, str):
            return self.get(node).build(None, **overrides)
        name = node.get("name")
        if not isinstance(name, str):
            raise ConfigError(f"{self.kind} config has no 'name' key: {dict(node)}")
        return self.get(name).build(node, **overrides)

    def __iter__(self) -> Iterator[Implementation[T]]:
        return iter(self._items[n] for n in self.names())

    def __contains__(self, name: object) -> bool:
        return name in self._items


@dataclass
class Registries:
    """Every kind's registry; built by :func:`graspaff.plugins.load_registries`."""

    kinds: dict[str, Registry[Any]] = field(default_factory=dict)

    def __getitem__(self, kind: str) -> Registry[Any]:
        try:
            return self.kinds[kind]
        except KeyError:
            raise UnknownImplementation("kind", kind, sorted(self.kinds)) from None


@dataclass
class RunContext:
    """What a task gets besides its config: the registries and where to write."""

    registries: Registries
    output_dir: Path
    console: Any = None  # a rich Console
