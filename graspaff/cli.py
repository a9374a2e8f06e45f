"""The ``graspaff`` command: a Hydra app that runs the task its config names."""

from __future__ import annotations

import dataclasses
import difflib
import sys
from collections.abc import Sequence
from pathlib import Path

import hydra
import yaml
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig
from rich.console import Console

from graspaff.config import check_values, store_configs, with_defaults
from graspaff.plugins import load_registries
from graspaff.registry import ConfigError, GraspaffError, Registries, RunContext


def config_dir() -> Path:
    """The primary config folder: ``conf/`` beside the package (an editable install)."""
    return Path(__file__).resolve().parent.parent / "conf"


def run_task(cfg: DictConfig, registries: Registries, output_dir: Path, console: Console) -> dict:
    """Run the task ``cfg.task`` names, with ``reasoner`` and ``scene`` defaulted."""
    cfg = with_defaults(cfg)
    check_values(cfg)
    task = registries["task"].build(cfg.task)
    result: dict = task(cfg, RunContext(registries, output_dir, console))
    return result


def default_choices() -> dict[str, list[str]]:
    """{group: [implementation]} as the primary config's defaults list and its stated
    ``default_reasoner`` and ``default_scene`` choose them."""
    primary = yaml.safe_load((config_dir() / "config.yaml").read_text())
    chosen: dict[str, list[str]] = {}
    for entry in primary.get("defaults", []):
        if isinstance(entry, dict):
            for key, value in entry.items():
                group = str(key).removeprefix("optional ").strip()
                if isinstance(value, str) and group != "experiment":
                    chosen[group] = [value]
    chosen["reasoner"] = [str(primary.get("default_reasoner", "mln"))]
    chosen["scene"] = [str(primary.get("default_scene", "office"))]
    return chosen


def check_overrides(overrides: Sequence[str], registries: Registries) -> None:
    """Refuse, before Hydra composes anything, an override that names an unregistered
    implementation (``robot=bogus``: an ``optional`` defaults entry would drop it without a
    word) or a field its implementation lacks (``reasoner.sigmaa=1``), with the names that
    exist and the closest one."""
    chosen = default_choices()
    for override in overrides:
        kind, sep, value = override.lstrip("+~").partition("=")
        if sep and kind in registries.kinds and value not in ("", "null"):
            names = [name.strip() for name in value.split(",")]  # a sweep lists several
            for name in names:
                registries[kind].get(name)
            chosen[kind] = names
    for override in overrides:
        key, sep, _ = override.lstrip("+~").partition("=")
        kind, dot, name = key.partition(".")
        if not (sep and dot) or kind not in registries.kinds or kind not in chosen:
            continue
        field_name = name.split(".")[0]
        for impl in chosen[kind]:
            fields = [f.name for f in dataclasses.fields(registries[kind].get(impl).config)]
            if field_name not in fields:
                close = difflib.get_close_matches(field_name, fields, n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                raise ConfigError(
                    f"{key}: {kind} {impl!r} has no field {field_name!r}; its fields are: "
                    f"{', '.join(fields) or '(none)'}{hint}"
                )


def help_text(registries: Registries) -> str:
    """``graspaff --help``: usage, and every config group with its implementations (the
    default marked ``*``), read from the registries (Hydra's own help: ``--hydra-help``)."""
    chosen = default_choices()
    lines = [
        "graspaff: robot grasp-affordance reasoning (Algorithm 1 of Ardón et al. 2019).",
        "",
        "usage: graspaff [GROUP=NAME ...] [+reasoner=NAME] [+scene=NAME] [KEY=VALUE ...]",
        "       graspaff -m GROUP=A,B ...   (a sweep; results combined at the end)",
        "       graspaff --cfg job          (the composed config)",
        "",
        "groups (* the default; reasoner and scene are chosen with +):",
    ]
    for kind in sorted(registries.kinds):
        names = [
            name + ("*" if name in chosen.get(kind, []) else "")
            for name in registries[kind].names()
        ]
        lines.append(f"  {kind}: {', '.join(names) or '(none installed)'}")
    for group in ("features", "experiment"):  # the YAML groups of conf/
        names = sorted(p.stem for p in (config_dir() / group).glob("*.yaml"))
        names = [n + ("*" if n in chosen.get(group, []) else "") for n in names]
        lines.append(f"  {group}: {', '.join(names)}")
    lines += [
        "",
        "settings: docs/configs.md lists every key (a task's own under task., as",
        "task.per_class=3); `graspaff task=list` describes the tasks;",
        "Hydra's own options: graspaff --hydra-help",
    ]
    return "\n".join(lines)


def wide_console() -> Console:
    """A console for tables: the terminal's width, or 200 columns when the output goes to a
    log or a file (tables wrap in a terminal and are never cut in a log)."""
    console = Console()
    return console if console.is_terminal else Console(width=200)


def job(cfg: DictConfig) -> None:
    """One Hydra job.  It builds its registries and console itself, so a launcher that ships
    jobs to other processes (submitit) has nothing unpicklable to carry."""
    console = wide_console()
    try:
        run_task(cfg, load_registries(), Path(HydraConfig.get().runtime.output_dir), console)
    except GraspaffError as exc:
        console.print(f"[bold red]error:[/] {exc}")
        sys.exit(2)


def main() -> None:
    """Entry point of the ``graspaff`` console script."""
    try:
        registries = load_registries()
        if "--help" in sys.argv[1:] or "-h" in sys.argv[1:]:
            print(help_text(registries))
            return
        store_configs(registries)
        check_overrides(sys.argv[1:], registries)
    except GraspaffError as exc:
        Console().print(f"[bold red]error:[/] {exc}")
        sys.exit(2)
    hydra.main(version_base="1.3", config_path=str(config_dir()), config_name="config")(job)()


if __name__ == "__main__":
    main()
