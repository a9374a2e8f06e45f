"""How fast the ``graspaff`` command answers before any work: ``task=list``, ``--help`` and a
config typo (target ≤ 3 s each on this machine's 2 cores).

    .venv/bin/python benchmarks/bench_startup.py [--repeats 3] [--markdown]

Each command runs in a fresh process (``sys.executable -m graspaff``) in a temporary folder, so
the run dir it makes is thrown away; the figure is the median wall time of ``--repeats`` runs.
Other work sharing the cores makes the figures pessimistic; say so when quoting.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time

COMMANDS = {"task=list": ["task=list"], "--help": ["--help"], "robot=pr3": ["robot=pr3"]}
TARGET_S = 3.0


def wall(args: list[str], cwd: str) -> float:
    start = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "graspaff", *args],
        cwd=cwd,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        check=False,
    )
    return time.perf_counter() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--markdown", action="store_true", help="print the table in markdown")
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as cwd:
        for name, command in COMMANDS.items():
            times = [wall(command, cwd) for _ in range(max(1, args.repeats))]
            median = statistics.median(times)
            rows.append((name, median, median / TARGET_S))
    if args.markdown:
        from graspaff.markdown import measured_on

        print(f"{measured_on()}; median of {max(1, args.repeats)} runs\n")
        print("| command | wall time (median) | target | ratio |")
        print("|---|---:|---:|---:|")
        for name, median, ratio in rows:
            print(f"| `graspaff {name}` | {median:.2f} s | ≤ {TARGET_S:.0f} s | {ratio:.2f} |")
    else:
        for name, median, ratio in rows:
            print(f"{name:<22} {median:6.2f} s   target {TARGET_S:.0f} s   ratio {ratio:.2f}")


if __name__ == "__main__":
    main()
