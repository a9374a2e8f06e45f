"""Benchmark of graspaff.mln on the Ardón et al. (2019) pracmln data (plain script; prints figures).

    python benchmarks/bench_mln.py

Figures: learning on all 703 worlds with the authors' predicate.txt + formula.txt (BPLL and PLL),
one exact query on inference_data.txt with its answers dropped, and 1,000 queries in one batch.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from pathlib import Path

from graspaff.mln import MLN, compile_mln, learn, read_databases

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "datasets" / "ardon2019"
ANSWERS = ["hasAffordance", "graspRegion"]


def best_of(fn: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def report(name: str, seconds: float, target: float) -> None:
    print(
        f"{name:<48} {seconds * 1e3:10.1f} ms   target {target * 1e3:8.0f} ms"
        f"   ratio {seconds / target:5.2f}"
    )


def main() -> None:
    if not (DATA / "data.txt").is_file():
        raise SystemExit(f"dataset not found at {DATA}")
    templates = MLN.from_file([DATA / "predicate.txt", DATA / "formula.txt"])
    worlds = read_databases(DATA / "data.txt", templates)
    for method in ("bpll", "pll"):
        seconds = best_of(functools.partial(learn, templates, worlds, method=method), 2)
        report(f"learn {method}, 703 worlds, 25,350 formulas", seconds, 10.0)

    learnt = MLN.from_file(DATA / "learnt_mln.mln")
    evidence = read_databases(DATA / "inference_data.txt", learnt)[0].without(ANSWERS)
    model = compile_mln(learnt, databases=worlds)
    single = best_of(lambda: model.query(evidence, ANSWERS), 20)
    report("one exact query (learnt_mln, 19 hidden atoms)", single, 0.010)

    batch = [db.without(ANSWERS) for db in worlds]
    batch = (batch * 2)[:1000]
    matrix = model.evidence(batch)
    seconds = best_of(lambda: model.query_batch(matrix, ANSWERS), 3)
    report("1,000 exact queries (batch)", seconds, 1.0)
    seconds = best_of(
        lambda: model.query_batch(matrix, "hasAffordance(x,?a) ^ graspRegion(x,?g)"), 3
    )
    report("1,000 conjunctive queries (78 groundings each)", seconds, 1.0)


if __name__ == "__main__":
    main()
