"""Benchmark of graspaff.mln on the Ardón et al. (2019) pracmln data and pracmln's examples (plain
script; prints figures).

    python benchmarks/bench_mln.py [--only learn|exact|samplers|meals] [--samples N --chains N ...]
        [--markdown]
    python benchmarks/bench_mln.py --against ../wt-base [--rounds 2] [--markdown]

Figures: learning on all 703 worlds with the authors' predicate.txt + formula.txt (BPLL and PLL),
one exact query on inference_data.txt with its answers dropped, 1,000 queries in one batch; the
samplers (time per sample = wall time / (samples x chains), worst error against exact) on every
pracmln example query with exact references and on the authors' query world (2,000 samples); and
parsing + grounding pracmln's ``meals`` example.  ``--samples/--chains/--burn-in`` set the sampler
runs (default: the engine's defaults); the script uses only ``model.query``, so it also runs against
older commits (``PYTHONPATH=<other worktree>``) for side-by-side figures.  ``--markdown`` prints
the figures as the markdown tables of ``docs/benchmarks.md`` instead, with the date and machine.

``--against DIR`` compares the samplers' time per sample with another checkout (e.g. a git
worktree of an older commit): every reference query and method runs in a fresh process, with
``PYTHONPATH=DIR`` and with this checkout in turn (the order swapped each round), each at its own
defaults; the table gives the best time per sample of each over ``--rounds`` and their ratio.
"""

from __future__ import annotations

import argparse
import functools
import inspect
import json
import os
import subprocess
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import graspaff.mln
from graspaff.mln import MLN, compile_mln, learn, read_databases
from graspaff.mln.compiled import CompiledModel
from graspaff.mln.database import Database

SHARED = Path(__file__).resolve().parents[1] / ".." / "shared" / "datasets"
DATA = SHARED / "ardon2019"
EXAMPLES = SHARED / "pracmln-examples"
ANSWERS = ["hasAffordance", "graspRegion"]
# pracmln's references hold in the open world except for these (closed-world predicates)
CLOSED_WORLD = {"hmm", "smokers"}
# pracmln 1.2.4 on the same examples, from the dataset README and issue 35 (not re-measured here)
PRACMLN_NOTES = [
    "pracmln 1.2.4 Gibbs: about 0.70 off exact on alarm noisy-or (near-deterministic logx(0)"
    " weights), no warning",
    "pracmln 1.2.4 parses meals (2.4 MB) in about 170 s",
]


def best_of(fn: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


@dataclass
class Figures:
    """A run's figures: printed as they come, or (``markdown``) as tables at the end."""

    markdown: bool
    json_lines: bool = False
    timed: list[tuple[str, str, str, str]] = field(default_factory=list)
    ratios: list[tuple[str, str, str, str, str, str]] = field(default_factory=list)
    samplers: list[tuple[str, str, str, str, str]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def say(self, text: str) -> None:
        if not self.markdown and not self.json_lines:
            print(text)

    def report(self, name: str, seconds: float, target: float) -> None:
        self.say(
            f"{name:<48} {seconds * 1e3:10.1f} ms   target {target * 1e3:8.0f} ms"
            f"   ratio {seconds / target:5.2f}"
        )
        measured = f"{seconds:.2f} s" if seconds >= 1 else f"{seconds * 1e3:.1f} ms"
        wanted = f"{target:g} s" if target >= 1 else f"{target * 1e3:g} ms"
        self.timed.append((name, measured, wanted, f"{seconds / target:.2f}"))

    def sampler(
        self, name: str, method: str, per_sample_s: float, wall_s: float, error: float, warned: bool
    ) -> None:
        flag = "  (mixing warning)" if warned else ""
        if self.json_lines:
            row = {"name": name, "method": method, "per_sample_s": per_sample_s, "error": error}
            print(json.dumps(row | {"wall_s": wall_s, "warned": warned}))
        self.say(
            f"{name:<58} {method:<6} {per_sample_s * 1e6:10.2f} {wall_s:8.3f} {error:8.4f}{flag}"
        )
        self.samplers.append(
            (name, method, f"{per_sample_s * 1e6:.2f}", f"{wall_s:.3f}", f"{error:.4f}" + flag)
        )

    def compared(self, name: str, method: str, base: float, new: float, error: float) -> None:
        self.say(
            f"{name:<58} {method:<6} {base * 1e6:10.2f} {new * 1e6:8.3f} {base / new:7.0f}x"
            f" {error:8.4f}"
        )
        self.ratios.append(
            (
                name,
                method,
                f"{base * 1e6:.2f}",
                f"{new * 1e6:.3f}",
                f"{base / new:.0f}×",
                f"{error:.4f}",
            )
        )

    def note(self, text: str) -> None:
        self.say(f"note: {text}")
        self.notes.append(text)

    def print_markdown(self) -> None:
        # imported here so that the plain figures also run against older commits
        from graspaff.markdown import markdown_table, measured_on

        print(measured_on())
        if self.samplers:
            header = ("example / evidence", "method", "µs per sample", "wall s", "error vs exact")
            print("\n" + markdown_table(header, self.samplers))
        if self.ratios:
            columns = (
                "example / evidence",
                "method",
                "µs per sample, other",
                "µs per sample, this",
                "ratio",
                "error vs exact, this",
            )
            print("\n" + markdown_table(columns, self.ratios))
        if self.timed:
            print("\n" + markdown_table(("figure", "measured", "target", "ratio"), self.timed))
        for text in self.notes:
            print(f"\n{text}.")


def sampler_settings(args: argparse.Namespace) -> dict[str, int]:
    """The sampler settings given on the command line, else the engine's defaults."""
    defaults = inspect.signature(CompiledModel.query).parameters
    out = {}
    for name in ("samples", "chains", "burn_in"):
        value = getattr(args, name)
        out[name] = value if value is not None else int(defaults[name].default)
    return out


def run_sampler(
    model: CompiledModel,
    db: Database,
    queries: list[str],
    method: str,
    closed: bool,
    settings: dict[str, int],
) -> tuple[dict[str, float], float, bool]:
    """Results, wall time and whether the run warned (poor mixing)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        start = time.perf_counter()
        result = model.query(
            db,
            queries,
            method=method,
            seed=0,
            closed_world=closed,
            samples=settings["samples"],
            chains=settings["chains"],
            burn_in=settings["burn_in"],
        )
        seconds = time.perf_counter() - start
    return result, seconds, bool(caught)


def bench_samplers(
    figures: Figures, settings: dict[str, int], methods: list[str], case: int | None = None
) -> None:
    case_index = case
    n = settings["samples"] * settings["chains"]
    figures.say(
        f"samplers: {settings['chains']} chains x {settings['samples']} samples"
        f" (+{settings['burn_in']} burn-in), seed 0; per-sample time = wall / {n:,}"
    )
    if (EXAMPLES / "reference_marginals.json").is_file():
        cases = json.loads((EXAMPLES / "reference_marginals.json").read_text())
        figures.say(f"{'example':<58} {'method':<6} {'us/sample':>10} {'wall s':>8} {'error':>8}")
        worst = {"gibbs": 0.0, "mcsat": 0.0}
        for index, case in enumerate(cases):
            if index != case_index and case_index is not None:
                continue
            name = f"{Path(case['mln']).stem} / {Path(case['dbs'][0]).stem}"
            mln = MLN.from_file(EXAMPLES / case["mln"], grammar=case["grammar"].lower())
            db = read_databases(EXAMPLES / case["dbs"][0], mln)[0]
            queries = case["queries"].split(",")
            closed = case["mln"].split("/")[0] in CLOSED_WORLD
            model = compile_mln(mln, databases=[db])
            exact = model.query(db, queries, closed_world=closed)
            for method in methods if case_index is not None else ():
                # one query alone in a process: a short run first, so both sides time a warm one
                run_sampler(model, db, queries, method, closed, settings | {"samples": 10})
            for method in methods:
                result, seconds, warned = run_sampler(model, db, queries, method, closed, settings)
                error = max(abs(result[k] - exact[k]) for k in exact)
                worst[method] = max(worst[method], error)
                figures.sampler(name, method, seconds / n, seconds, error, warned)
        figures.say("worst error: " + ", ".join(f"{m} {worst[m]:.4f}" for m in methods))
    else:
        figures.note(f"pracmln examples not found at {EXAMPLES}")
    if case_index is not None:
        return
    if (DATA / "learnt_mln.mln").is_file():
        learnt = MLN.from_file(DATA / "learnt_mln.mln")
        evidence = read_databases(DATA / "inference_data.txt", learnt)[0].without(ANSWERS)
        model = compile_mln(learnt, databases=[evidence])
        exact = model.query(evidence, ANSWERS)
        small = {"samples": 100, "chains": 20, "burn_in": 20}
        for method in methods:
            seconds = best_of(
                functools.partial(run_sampler, model, evidence, ANSWERS, method, True, small), 5
            )
            result, _, _ = run_sampler(model, evidence, ANSWERS, method, True, small)
            error = max(abs(result[k] - exact[k]) for k in exact)
            figures.report(
                f"authors' query world, {method}, 20 x 100 samples (error {error:.4f})",
                seconds,
                0.2,
            )
    for note in PRACMLN_NOTES:
        figures.note(note)


def bench_meals(figures: Figures) -> None:
    path = EXAMPLES / "meals"
    if not path.is_dir():
        figures.note(f"meals example not found at {path}")
        return
    start = time.perf_counter()
    mln = MLN.from_file(path / "mlns" / "meals_any_for.mln", grammar="standard")
    parsed = time.perf_counter()
    db = read_databases(path / "dbs" / "query1.db", mln)[0]
    compile_mln(mln, databases=[db])
    done = time.perf_counter()
    figures.report("meals: parse meals_any_for.mln (2.4 MB)", parsed - start, 5.0)
    figures.report("meals: parse + ground (query1.db)", done - start, 5.0)


def compare(figures: Figures, other: Path, rounds: int, methods: list[str]) -> None:
    """Per-sample time of every reference query against the checkout ``other``, alternating."""
    here = Path(__file__).resolve().parents[1]
    cases = json.loads((EXAMPLES / "reference_marginals.json").read_text())
    figures.say(f"per-sample time against {other}, best of {rounds} alternating runs each")

    def one(tree: Path, index: int, method: str) -> tuple[float, float]:
        env = dict(os.environ, PYTHONPATH=str(tree))
        command = [sys.executable, __file__, "--only", "samplers", "--methods", method]
        out = subprocess.run(
            [*command, "--case", str(index), "--json"],
            env=env,
            check=True,
            capture_output=True,
            text=True,
        ).stdout
        row = json.loads(out.strip().splitlines()[-1])
        return float(row["per_sample_s"]), float(row["error"])

    for index, case in enumerate(cases):
        name = f"{Path(case['mln']).stem} / {Path(case['dbs'][0]).stem}"
        for method in methods:
            theirs: list[tuple[float, float]] = []
            ours: list[tuple[float, float]] = []
            for r in range(rounds):
                order = [(other, theirs), (here, ours)]
                for tree, times in order if r % 2 == 0 else order[::-1]:
                    times.append(one(tree, index, method))
            base, new = min(t for t, _ in theirs), min(t for t, _ in ours)
            error = max(e for _, e in ours)
            figures.compared(name, method, base, new, error)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=["learn", "exact", "samplers", "meals"])
    parser.add_argument("--samples", type=int)
    parser.add_argument("--chains", type=int)
    parser.add_argument("--burn-in", type=int)
    parser.add_argument("--methods", default="gibbs,mcsat", help="samplers to run, comma-separated")
    parser.add_argument("--markdown", action="store_true", help="print markdown tables at the end")
    parser.add_argument("--case", type=int, help="samplers: only this reference query (index)")
    parser.add_argument("--json", action="store_true", help="samplers: a JSON line per figure")
    parser.add_argument("--against", type=Path, help="compare per-sample times with a checkout")
    parser.add_argument("--rounds", type=int, default=2, help="--against: runs of each")
    args = parser.parse_args()
    figures = Figures(markdown=args.markdown, json_lines=args.json)
    figures.say(f"graspaff.mln from {Path(graspaff.mln.__file__).parent}")
    if args.against is not None:
        compare(figures, args.against.resolve(), args.rounds, args.methods.split(","))
    else:
        bench_all(figures, args)
    if args.markdown:
        figures.print_markdown()


def bench_all(figures: Figures, args: argparse.Namespace) -> None:
    if args.only in (None, "samplers"):
        bench_samplers(figures, sampler_settings(args), args.methods.split(","), args.case)
    if args.only in (None, "meals"):
        bench_meals(figures)
    if args.only not in (None, "learn", "exact"):
        return
    if not (DATA / "data.txt").is_file():
        raise SystemExit(f"dataset not found at {DATA}")
    templates = MLN.from_file([DATA / "predicate.txt", DATA / "formula.txt"])
    worlds = read_databases(DATA / "data.txt", templates)
    for method in ("bpll", "pll") if args.only in (None, "learn") else ():
        seconds = best_of(functools.partial(learn, templates, worlds, method=method), 2)
        figures.report(f"learn {method}, 703 worlds, 25,350 formulas", seconds, 10.0)
    if args.only == "learn":
        return

    learnt = MLN.from_file(DATA / "learnt_mln.mln")
    evidence = read_databases(DATA / "inference_data.txt", learnt)[0].without(ANSWERS)
    model = compile_mln(learnt, databases=worlds)
    single = best_of(lambda: model.query(evidence, ANSWERS), 20)
    figures.report("one exact query (learnt_mln, 19 hidden atoms)", single, 0.010)

    batch = [db.without(ANSWERS) for db in worlds]
    batch = (batch * 2)[:1000]
    matrix = model.evidence(batch)
    seconds = best_of(lambda: model.query_batch(matrix, ANSWERS), 3)
    figures.report("1,000 exact queries (batch)", seconds, 1.0)
    seconds = best_of(
        lambda: model.query_batch(matrix, "hasAffordance(x,?a) ^ graspRegion(x,?g)"), 3
    )
    figures.report("1,000 conjunctive queries (78 groundings each)", seconds, 1.0)


if __name__ == "__main__":
    main()
