"""graspaff.mln — a vectorised Markov logic network engine reading and writing pracmln/Alchemy
files.

>>> mln = MLN.from_file(["predicate.txt", "formula.txt"])            # doctest: +SKIP
>>> learnt = learn(mln, read_databases("data.txt", mln), method="bpll")  # doctest: +SKIP
>>> infer(learnt, evidence, ["hasAffordance"])                      # doctest: +SKIP
"""

from .compiled import CompiledModel, compile_mln
from .database import Database, atom_name, parse_ground_atom, read_databases, write_databases
from .errors import MLNError, MLNEvidenceError, MLNInferenceError, MLNSyntaxError, MLNWarning
from .inference import infer
from .learn import learn
from .logic import Formula, Predicate
from .model import MLN

compile = compile_mln

__all__ = [
    "MLN",
    "CompiledModel",
    "Database",
    "Formula",
    "MLNError",
    "MLNEvidenceError",
    "MLNInferenceError",
    "MLNSyntaxError",
    "MLNWarning",
    "Predicate",
    "atom_name",
    "compile",
    "compile_mln",
    "infer",
    "learn",
    "parse_ground_atom",
    "read_databases",
    "write_databases",
]
