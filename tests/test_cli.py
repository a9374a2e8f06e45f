from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def graspaff(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "graspaff", f"hydra.run.dir={cwd}/run", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=120,
    )


def test_list_task_shows_builtins(tmp_path: Path) -> None:
    done = graspaff("task=list", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "best" in done.stdout and "builtin" in done.stdout


def test_help_lists_every_group_with_its_default() -> None:
    from graspaff.cli import help_text
    from graspaff.plugins import load_registries

    text = help_text(load_registries())
    assert "usage: graspaff" in text
    assert "  select: best*" in text and "  reasoner: " in text and "mln*" in text
    assert "  features: all_location*, categorical, visual" in text
    assert "experiment: " in text and "--hydra-help" in text


def test_typo_in_a_root_key_fails_at_once(tmp_path: Path) -> None:
    done = graspaff("task=list", "objet=mug", cwd=tmp_path)
    assert done.returncode != 0
    assert "objet" in done.stderr


def test_unknown_task_lists_available(tmp_path: Path) -> None:
    done = graspaff("task=fly", cwd=tmp_path)
    assert done.returncode == 2
    assert "unknown task 'fly'; available:" in done.stdout and "list" in done.stdout


def test_unknown_reasoner_lists_available(tmp_path: Path) -> None:
    done = graspaff("task=list", "+reasoner=oracle_of_delphi", cwd=tmp_path)
    assert done.returncode == 2
    assert "unknown reasoner 'oracle_of_delphi'; available: decision_tree" in done.stdout


def test_an_unknown_name_in_an_optional_group_is_refused(tmp_path: Path) -> None:
    done = graspaff("task=list", "robot=pr3", cwd=tmp_path)
    assert done.returncode == 2
    assert "unknown robot 'pr3'" in done.stdout and "did you mean 'pr2'?" in done.stdout
    assert "Traceback" not in done.stdout + done.stderr


def test_check_overrides_names_the_group_and_suggests() -> None:
    import pytest

    import graspaff.builtin
    from graspaff.cli import check_overrides
    from graspaff.plugins import get_plugin_manager, load_registries
    from graspaff.registry import UnknownImplementation

    registries = load_registries(get_plugin_manager([graspaff.builtin], entry_points=False))
    check_overrides(
        ["+reasoner=mln,l1_logistic", "select=best", "seed=3", "robot=null"], registries
    )
    with pytest.raises(UnknownImplementation, match=r"unknown reasoner 'mnl'.*did you mean 'mln'"):
        check_overrides(["+reasoner=l1_logistic,mnl"], registries)
    with pytest.raises(UnknownImplementation, match=r"unknown select 'bset'"):
        check_overrides(["select=bset"], registries)
