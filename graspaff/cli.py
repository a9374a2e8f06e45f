"""The ``graspaff`` command: a Hydra app that runs the task its config names."""

from __future__ import annotations

import sys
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


def job(cfg: DictConfig) -> None:
    """One Hydra job.  It builds its registries and console itself, so a launcher that ships
    jobs to other processes (submitit) has nothing unpicklable to carry."""
    console = Console()
    try:
        run_task(cfg, load_registries(), Path(HydraConfig.get().runtime.output_dir), console)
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
