r"""Learn each shared pracmln example with pracmln 1.2.4 by its ``learn.conf`` and record
pracmln's objective in ``pracmln_objectives.json`` (read by ``test_pracmln_examples.py``).

Runs with pracmln's own Python, not the project's.  pracmln 1.2.4 installs from PyPI on Python
3.11 with two shims (its setup.py uses ``distutils.command.install`` without importing it, and its
query GUI imports ``StringVar`` from ``tkinter.filedialog``)::

    python3 -m venv /tmp/pracvenv
    /tmp/pracvenv/bin/pip install "setuptools<58" wheel
    printf 'import distutils.command.install\nimport tkinter, tkinter.filedialog\n%s\n' \
        'tkinter.filedialog.StringVar = tkinter.StringVar' \
        > /tmp/pracvenv/lib/python3.11/site-packages/sitecustomize.py
    /tmp/pracvenv/bin/pip install --no-build-isolation pracmln==1.2.4
    /tmp/pracvenv/bin/python tests/mln/pracmln_objectives.py [EXAMPLES_DIR]
    /tmp/pracvenv/bin/python tests/mln/pracmln_objectives.py --at MLN DB SEED   # one value


The objective is pracmln's ``learner.f``: the log pseudo-likelihood of the training databases
(plus the Gaussian log prior where ``use_prior`` is on), at the weights pracmln learns and at its
start (``#fixweight`` and hard formulas at their weights, the others 0).  Recorded negated, as the
project reports it (a loss: lower is better).  ``--at`` prints pracmln's objective on the
PRACGrammar files MLN and DB at the weights ``numpy.random.default_rng(SEED).normal(size=F)``.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from pracmln import MLN, Database  # type: ignore[import-not-found]
from pracmln.mln.learning.bpll import BPLL  # type: ignore[import-not-found]
from pracmln.mln.learning.multidb import MultipleDatabaseLearner  # type: ignore[import-not-found]

HERE = Path(__file__).resolve().parent
EXAMPLES = HERE.parents[1] / ".." / "shared" / "datasets" / "pracmln-examples"
#: examples whose learn.conf asks for BPLL (hmm asks for CLL; meals' is too large to run here)
NAMES = ["alarm", "smokers", "tweety", "vegetarians"]


def objective(folder: Path) -> dict[str, object]:
    conf = json.loads((folder / "learn.conf").read_text())
    assert conf["method"] == "BPLL", conf["method"]
    mln = MLN(
        grammar=conf["grammar"], logic=conf["logic"], mlnfile=str(folder / "mlns" / conf["mln"])
    )
    dbs = Database.load(mln, str(folder / "dbs" / conf["db"]))
    params: dict[str, object] = {"verbose": False, "multicore": False}
    if int(conf["use_prior"]):
        params["prior_mean"] = float(conf["prior_mean"])
        params["prior_stdev"] = float(conf["prior_stdev"])
    start = time.perf_counter()
    newmln = mln.materialize(*dbs)
    if len(dbs) == 1:
        learner = BPLL(newmln.ground(dbs[0]), **params)
    else:
        learner = MultipleDatabaseLearner(newmln, dbs, BPLL, **params)
    learner.run(**params)
    seconds = time.perf_counter() - start
    learnt = learner._varweights()
    return {
        "mln": conf["mln"],
        "db": conf["db"],
        "databases": len(dbs),
        "formulas": len(newmln.formulas),
        "objective": -float(learner.f(learnt)),
        "objective_at_start": -float(learner.f([0.0] * len(learnt))),
        "weights": [float(w) for w in learner._w],
        "seconds": round(seconds, 2),
    }


def objective_at(mln_path: str, db_path: str, seed: int) -> float:
    import numpy as np

    mln = MLN(grammar="PRACGrammar", logic="FirstOrderLogic", mlnfile=mln_path)
    dbs = Database.load(mln, db_path)
    newmln = mln.materialize(*dbs)
    learner = MultipleDatabaseLearner(newmln, dbs, BPLL, verbose=False, multicore=False)
    for one in learner.learners:
        one._prepare()
    weights = np.random.default_rng(seed).normal(size=len(newmln.formulas))
    return -float(learner._f(list(weights)))


def main() -> None:
    if sys.argv[1:2] == ["--at"]:
        print(repr(objective_at(sys.argv[2], sys.argv[3], int(sys.argv[4]))))
        return
    examples = Path(sys.argv[1]) if len(sys.argv) > 1 else EXAMPLES
    out = {
        "pracmln": "1.2.4",
        "command": "/tmp/pracvenv/bin/python tests/mln/pracmln_objectives.py",
        "examples": {name: objective(examples / name) for name in NAMES},
    }
    (HERE / "pracmln_objectives.json").write_text(json.dumps(out, indent=2) + "\n")
    for name, row in out["examples"].items():  # type: ignore[attr-defined]
        print(f"{name:<12} {row['objective']:.9g} (at start: {row['objective_at_start']:.9g})")


if __name__ == "__main__":
    main()
