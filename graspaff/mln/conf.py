"""pracmln's ``learn.conf`` / ``query.conf`` files, read into the settings of ``graspaff-mln``.

pracmln writes them as JSON (older versions as a Python dict literal, read here with
:func:`ast.literal_eval`, never ``eval``).  Settings that change the result and that the engine
lacks are refused by name; settings that only steer pracmln's tools (GUI, logging, profiling,
multiprocessing) are ignored.
"""

from __future__ import annotations

import ast
import json
from dataclasses import dataclass, field
from pathlib import Path

from .errors import MLNError, read_source

__all__ = ["LEARN_METHODS", "QUERY_METHODS", "PracmlnConf", "read_conf"]

#: pracmln learner → ours (BPLL_CG is BPLL with another grounder: the same objective).
LEARN_METHODS = {"BPLL": "bpll", "BPLL_CG": "bpll", "PLL": "pll"}
#: pracmln inference method → ours.
QUERY_METHODS = {"EnumerationAsk": "exact", "MCSAT": "mcsat", "GibbsSampler": "gibbs"}

#: Keys that steer pracmln's tools only and do not change the answer.
_TOOL_KEYS = {
    "profile",
    "verbose",
    "multicore",
    "save",
    "window_loc",
    "dir",
    "output_filename",
    "shuffle",
    "pattern",
    "incremental",
    "ignore_zero_weight_formulas",
}


@dataclass
class PracmlnConf:
    """The settings of one pracmln config file; paths resolved against the file's folder."""

    path: Path
    mln: list[Path] = field(default_factory=list)
    db: list[Path] = field(default_factory=list)
    grammar: str | None = None
    method: str | None = None
    #: Why the conf's method cannot run (raised only when no method is given beside the conf).
    method_problem: str | None = None
    queries: str | None = None
    closed_world: bool | None = None
    closed_world_preds: list[str] = field(default_factory=list)
    prior_sigma: float | None = None
    use_initial_weights: bool = False
    samples: int | None = None
    ignored: list[str] = field(default_factory=list)

    def fail(self, key: str, message: str) -> MLNError:
        return MLNError(f"{self.path}: {key!r}: {message}")


def _flag(conf: PracmlnConf, raw: dict[str, object], key: str) -> bool:
    value = raw.get(key, 0)
    if value in (0, 1, True, False, "0", "1", "True", "False", "true", "false", ""):
        return str(value).lower() in ("1", "true")
    raise conf.fail(key, f"expected 0 or 1, got {value!r}")


def _number(conf: PracmlnConf, raw: dict[str, object], key: str) -> float:
    value = raw.get(key, 0)
    try:
        return float(str(value))
    except ValueError:
        raise conf.fail(key, f"expected a number, got {value!r}") from None


def _find(conf: PracmlnConf, name: str, folder: str) -> Path:
    """A file named in the conf: beside it, or in its ``mlns/`` or ``dbs/`` folder (pracmln's
    project layout)."""
    base = conf.path.parent
    for candidate in (base / name, base / folder / name):
        if candidate.is_file():
            return candidate
    raise MLNError(f"{conf.path}: no file {name!r} in {base} or {base / folder}")


def _params(conf: PracmlnConf, text: str) -> dict[str, str]:
    """``"p=0.6,maxsteps=1000"`` → ``{"p": "0.6", "maxsteps": "1000"}``."""
    out: dict[str, str] = {}
    for item in (part.strip() for part in text.split(",")):
        if not item:
            continue
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise conf.fail("params", f"expected name=value items separated by ',', got {item!r}")
        out[key.strip()] = value.strip()
    return out


def _load(path: Path) -> dict[str, object]:
    text = read_source(path)
    try:
        raw = json.loads(text)
    except json.JSONDecodeError as exc:
        try:
            raw = ast.literal_eval(text)
        except (ValueError, SyntaxError, MemoryError, RecursionError):
            raise MLNError(
                f"{path}:{exc.lineno}:{exc.colno}: expected a pracmln config (a JSON object): "
                f"{exc.msg}"
            ) from None
    if not isinstance(raw, dict) or not all(isinstance(k, str) for k in raw):
        raise MLNError(f"{path}: expected a pracmln config (a JSON object of settings)")
    return raw


def read_conf(path: str | Path, command: str) -> PracmlnConf:
    """Read pracmln's ``learn.conf`` (``command="learn"``) or ``query.conf`` (``"query"``)."""
    conf = PracmlnConf(Path(path))
    raw = _load(conf.path)
    logic = str(raw.get("logic", "FirstOrderLogic") or "FirstOrderLogic")
    if logic != "FirstOrderLogic":
        raise conf.fail("logic", f"{logic!r} is not supported; use 'FirstOrderLogic'")
    if raw.get("grammar"):
        conf.grammar = str(raw["grammar"])
    if raw.get("mln"):
        conf.mln = [_find(conf, str(raw["mln"]), "mlns")]
    if raw.get("db"):
        conf.db = [_find(conf, str(raw["db"]), "dbs")]
    if _flag(conf, raw, "ignore_unknown_preds"):
        raise conf.fail("ignore_unknown_preds", "skipping unknown predicates is not supported")
    method = str(raw.get("method", "") or "")
    params = _params(conf, str(raw.get("params", "") or ""))
    if command == "learn":
        if method:
            if method in LEARN_METHODS:
                conf.method = LEARN_METHODS[method]
            else:
                conf.method_problem = str(
                    conf.fail(
                        "method",
                        f"pracmln's learner {method!r} is not supported; graspaff-mln learns by "
                        f"{', '.join(sorted(LEARN_METHODS))} (give --method pll|bpll)",
                    )
                )
        if _flag(conf, raw, "discr_preds"):
            raise conf.fail("discr_preds", "discriminative learning is not supported")
        if _flag(conf, raw, "use_prior"):
            if _number(conf, raw, "prior_mean") != 0:
                raise conf.fail("prior_mean", "only a zero-mean Gaussian prior is supported")
            sigma = _number(conf, raw, "prior_stdev")
            if not sigma > 0:
                raise conf.fail("prior_stdev", f"expected a positive number, got {sigma}")
            conf.prior_sigma = sigma
        conf.use_initial_weights = _flag(conf, raw, "use_initial_weights")
        if params:
            conf.ignored.extend(f"params {k}" for k in params)
    else:
        if method:
            if method in QUERY_METHODS:
                conf.method = QUERY_METHODS[method]
            else:
                conf.method_problem = str(
                    conf.fail(
                        "method",
                        f"pracmln's inference method {method!r} is not supported (no most-"
                        "probable-world or WCSP inference); use one of "
                        f"{', '.join(sorted(QUERY_METHODS))} (give --method exact|gibbs|mcsat)",
                    )
                )
        if _flag(conf, raw, "use_emln") and raw.get("emln"):
            raise conf.fail("use_emln", "evidence MLNs (emln) are not supported")
        conf.queries = str(raw.get("queries", "") or "") or None
        conf.closed_world = _flag(conf, raw, "cw")
        conf.closed_world_preds = [
            p.strip() for p in str(raw.get("cw_preds", "") or "").split(",") if p.strip()
        ]
        if "maxsteps" in params:
            try:
                conf.samples = int(params.pop("maxsteps"))
            except ValueError:
                raise conf.fail("params", "maxsteps must be a whole number") from None
        conf.ignored.extend(f"params {k}" for k in params)
    known = {
        "logic",
        "grammar",
        "mln",
        "db",
        "method",
        "params",
        "ignore_unknown_preds",
        "discr_preds",
        "use_prior",
        "prior_mean",
        "prior_stdev",
        "use_initial_weights",
        "qpreds",
        "epreds",
        "use_emln",
        "emln",
        "queries",
        "cw",
        "cw_preds",
    }
    conf.ignored.extend(k for k in raw if k not in known and k not in _TOOL_KEYS)
    return conf
