"""Brute-force reference: enumerate every world of a small MLN."""

from __future__ import annotations

from itertools import product

import numpy as np

from graspaff.mln import MLN, Database
from graspaff.mln.ground import ground_mln


def brute_marginals(
    mln: MLN, evidence: Database, queries: list[list[tuple[str, bool]]]
) -> np.ndarray:
    """P(conjunction) for conjunctions of (atom name, sign), summing over all non-evidence atoms."""
    model = ground_mln(mln, mln.collect_domains([evidence]))
    space = model.space
    n = space.n_atoms
    worlds = np.array(list(product([False, True], repeat=n)), dtype=bool)
    ok = np.ones(len(worlds), dtype=bool)
    logw = model.log_potential(worlds)
    for (pred, args), value in evidence.evidence.items():
        i = space.atom_index(pred, args)
        if value in (0.0, 1.0):
            ok &= worlds[:, i] == bool(value)
        else:
            logw = logw + np.where(worlds[:, i], np.log(value / (1 - value)), 0.0)
    for p in space.blocks.atoms:
        members = p[p >= 0]
        if len(members) > 1:
            count = worlds[:, members].sum(1)
            decl = space.predicates[space.atom_pred[members[0]]]
            ok &= count <= 1 if decl.soft else count == 1
    logw = np.where(ok, logw, -np.inf)
    prob = np.exp(logw - logw.max())
    prob /= prob.sum()
    index = {name: i for i, name in enumerate(space.names)}
    out = []
    for conj in queries:
        mask = np.ones(len(worlds), dtype=bool)
        for name, sign in conj:
            mask &= worlds[:, index[name]] == sign
        out.append(prob[mask].sum())
    return np.array(out)
