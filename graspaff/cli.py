"""The ``graspaff`` command: a Hydra app that runs the task its config names."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig
from rich.console import Console

from graspaff.config import store_configs, with_defaults
from graspaff.plugins import load_registries
from graspaff.registry import GraspaffError, Registries, RunContext


def config_dir() -> Path:
    """The primary config folder: ``conf/`` beside the package (an editable install)."""
    return Path(__file__).resolve().parent.parent / "conf"


def run_task(cfg: DictConfig, registries: Registries, output_dir: Path, console: Console) -> dict:
    """Run the task ``cfg.task`` names, with ``reasoner`` and ``scene`` defaulted."""
    cfg = with_defaults(cfg)
    task = registries["task"].build(cfg.task)
    result: dict = task(cfg, RunContext(registries, output_dir, console))
    return result


def check_overrides(overrides: Sequence[str], registries: Registries) -> None:
    """Refuse an override that names an unregistered implementation (``robot=bogus``): an
    ``optional`` defaults entry would otherwise drop it without a word."""
    for override in overrides:
        key, sep, value = override.lstrip("+~").partition("=")
        kind = "send" if key == "sim.send" else key
        if sep and kind in registries.kinds and value not in ("", "null"):
            for name in value.split(","):  # a multirun sweep lists several
                registries[kind].get(name.strip())


def job(cfg: DictConfig) -> None:
    """One Hydra job.  It builds its registries and console itself, so a launcher that ships
    jobs to other processes (submitit) has nothing unpicklable to carry."""
    console = Console()
    try:
        registries = load_registries()
        check_overrides(list(HydraConfig.get().overrides.task), registries)
        run_task(cfg, registries, Path(HydraConfig.get().runtime.output_dir), console)
    except GraspaffError as exc:
        console.print(f"[bold red]error:[/] {exc}")
        sys.exit(2)


def main() -> None:
    """Entry point of the ``graspaff`` console script."""
    try:
        store_configs(load_registries())
    except GraspaffError as exc:
        Console().print(f"[bold red]error:[/] {exc}")
        sys.exit(2)
    hydra.main(version_base="1.3", config_path=str(config_dir()), config_name="config")(job)()


if __name__ == "__main__":
    main()
