"""One-call inference: ground the MLN for the evidence's domains and answer the queries."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .compiled import compile_mln
from .database import Database
from .infer.driver import DEFAULT_BURN_IN, DEFAULT_CHAINS, DEFAULT_SAMPLES
from .model import MLN

__all__ = ["infer"]


def infer(
    mln: MLN,
    evidence: Database,
    queries: Sequence[str] | str,
    method: str = "exact",
    rng: np.random.Generator | None = None,
    seed: int | None = None,
    samples: int = DEFAULT_SAMPLES,
    burn_in: int = DEFAULT_BURN_IN,
    chains: int = DEFAULT_CHAINS,
    closed_world: bool = True,
) -> dict[str, float]:
    """Marginal probabilities of ground atoms / ground conjunctions given ``evidence``.

    ``queries``: predicate names (all their atoms not given as hard evidence) or conjunctions with
    ``?`` variables such as ``"hasAffordance(x,?a) ^ graspRegion(x,?g)"`` (one result per
    grounding).
    ``method``: ``"exact"`` (cutset enumeration), ``"gibbs"`` (block Gibbs) or ``"mcsat"``; the
    samplers use ``rng`` (or ``default_rng(seed)``), ``chains`` chains of ``burn_in`` +
    ``samples`` steps run together, and warn when the chains disagree (split R-hat).
    ``closed_world``: atoms of non-query predicates missing from the evidence are false.
    For many evidence worlds, :func:`graspaff.mln.compile_mln` once and use ``query_batch``.
    """
    model = compile_mln(mln, databases=[evidence])
    return model.query(evidence, queries, method, rng, seed, samples, burn_in, chains, closed_world)
