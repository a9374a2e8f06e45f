"""Sampling driver: runs a kernel's chains (burn-in, then samples), averages query indicators and
checks mixing across chains with the split-chain potential scale reduction (R-hat)."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from ..errors import MLNError
from .kernels import GibbsKernel, MCSATKernel
from .network import ReducedNetwork

__all__ = [
    "DEFAULT_BURN_IN",
    "DEFAULT_CHAINS",
    "DEFAULT_SAMPLES",
    "RHAT_LIMIT",
    "Kernel",
    "MLNMixingWarning",
    "SampleResult",
    "run_chains",
    "sample_marginals",
    "split_rhat",
    "warn_if_unmixed",
]

DEFAULT_SAMPLES = 1000
DEFAULT_BURN_IN = 100
DEFAULT_CHAINS = 128
RHAT_LIMIT = 1.05
"""Queries whose split R-hat exceeds this are reported as not mixed."""


class MLNMixingWarning(UserWarning):
    """The sampler's chains disagree (split R-hat above :data:`RHAT_LIMIT`)."""


BATCH_LIMIT = 2**22
"""Most values (steps × chains × watched atoms) a kernel returns at once."""


class Kernel(Protocol):
    def init(self, rng: np.random.Generator, chains: int) -> NDArray[np.bool_]: ...

    def steps(
        self, state: NDArray[np.bool_], rng: np.random.Generator, n: int, watch: NDArray[np.int64]
    ) -> tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.float64]]: ...


@dataclass(frozen=True)
class SampleResult:
    """Sampled query probabilities and, per query, the split R-hat across chains."""

    probs: NDArray[np.float64]
    rhat: NDArray[np.float64]
    samples: int
    chains: int

    @property
    def max_rhat(self) -> float:
        finite = self.rhat[~np.isnan(self.rhat)]
        return float(finite.max()) if len(finite) else 1.0

    @property
    def mixed(self) -> bool:
        return self.max_rhat <= RHAT_LIMIT


def split_rhat(
    first: NDArray[np.float64], second: NDArray[np.float64], n: int
) -> NDArray[np.float64]:
    """Split-chain R-hat of 0/1 indicators from per-chain means of the two halves ``[chains, Q]``
    (``n`` samples per half; a 0/1 sequence of mean ``m`` has variance ``m(1 − m) n/(n − 1)``).

    ``nan`` where there are too few samples; ``1`` where every half-chain has the same constant
    value; ``inf`` where the half-chains are constant but disagree."""
    if n < 2:
        return np.full(first.shape[1], np.nan)
    means = np.concatenate([first, second], axis=0)
    within = (means * (1 - means) * n / (n - 1)).mean(0)
    between = n * means.var(0, ddof=1)
    pooled = (n - 1) / n * within + between / n
    with np.errstate(divide="ignore", invalid="ignore"):
        rhat = np.sqrt(pooled / within)
    return np.where(within > 0, rhat, np.where(between > 0, np.inf, 1.0))


def run_chains(
    kernel: Kernel,
    indicator_atoms: NDArray[np.int64],
    indicator_signs: NDArray[np.bool_],
    rng: np.random.Generator,
    samples: int,
    burn_in: int,
    chains: int,
) -> SampleResult:
    """Mean over ``chains × samples`` states of the conjunctions ``world[:, atoms] == signs``.

    A query of one literal on a hidden atom averages the atom's conditional probability at its
    update instead of its 0/1 value (Rao-Blackwellisation: the same mean, a smaller variance); the
    split R-hat is computed from the 0/1 values.
    """
    if samples < 1 or chains < 1 or burn_in < 0:
        raise MLNError("samples and chains must be positive, burn_in non-negative")
    state = kernel.init(rng, chains)
    hidden = state.shape[1] - 3
    watch, flat_inverse = np.unique(indicator_atoms, return_inverse=True)
    inverse: NDArray[np.int64] = flat_inverse.reshape(indicator_atoms.shape)
    batch = int(max(1, min(64, BATCH_LIMIT // (chains * max(len(watch), 1)))))
    none = np.zeros(0, dtype=np.int64)
    for start in range(0, burn_in, batch):
        state, _, _ = kernel.steps(state, rng, min(batch, burn_in - start), none)
    # literals off the hidden atoms are padding (TRUE, true) here
    is_hidden = indicator_atoms < hidden
    single = is_hidden.sum(-1) == 1
    column = is_hidden.argmax(-1)
    rows = np.arange(len(indicator_atoms))
    rb_watch = inverse[rows, column]
    rb_signs = indicator_signs[rows, column]
    half = samples // 2
    n_q = indicator_atoms.shape[0]
    halves = np.zeros((2, chains, n_q))
    middle = np.zeros((chains, n_q))  # the middle states of an odd number of samples
    p_true = np.zeros((chains, n_q))
    # a query of one literal over a watched atom (the others TRUE padding) counts that atom's
    # values summed over the steps; the others are conjunctions evaluated step by step
    literal = (indicator_atoms != hidden + 1).sum(-1) == 1
    position = np.where(indicator_atoms != hidden + 1, inverse, -1).max(-1)
    positive = indicator_signs[rows, np.argmax(indicator_atoms != hidden + 1, -1)]
    conj = np.flatnonzero(~literal)
    sums = np.zeros((3, chains, len(watch)))  # values summed over the first half, middle, second
    conj_hits = np.zeros((3, chains, len(conj)))
    counts = np.zeros(3)
    for start in range(0, samples, batch):
        n = min(batch, samples - start)
        state, values, probs = kernel.steps(state, rng, n, watch)
        p_true += probs.sum(0)[:, rb_watch]
        step = start + np.arange(n)
        part = np.where(step < half, 0, np.where(step >= samples - half, 2, 1))
        hit = None
        if len(conj):
            hit = values[:, :, inverse[conj, 0]] == indicator_signs[conj, 0]
            for j in range(1, inverse.shape[1]):
                hit &= values[:, :, inverse[conj, j]] == indicator_signs[conj, j]
        for k in range(3):
            chosen = part == k
            if chosen.any():
                counts[k] += chosen.sum()
                sums[k] += values[chosen].sum(0)
                if hit is not None:
                    conj_hits[k] += hit[chosen].sum(0)
    parts = np.zeros((3, chains, n_q))
    one = sums[:, :, position[literal]]
    parts[:, :, literal] = np.where(positive[literal], one, counts[:, None, None] - one)
    parts[:, :, conj] = conj_hits
    halves[0], middle, halves[1] = parts[0], parts[1], parts[2]
    hits = (halves[0] + halves[1] + middle).sum(0)
    if hidden:
        p_sum = p_true.sum(0)
        total = np.where(single, np.where(rb_signs, p_sum, samples * chains - p_sum), hits)
    else:
        total = hits
    probs = total / (samples * chains)
    rhat = split_rhat(halves[0] / max(half, 1), halves[1] / max(half, 1), half)
    return SampleResult(probs, rhat, samples, chains)


def sample_marginals(
    net: ReducedNetwork,
    local_atoms: NDArray[np.int64],
    signs: NDArray[np.bool_],
    method: str,
    rng: np.random.Generator,
    samples: int,
    burn_in: int,
    chains: int,
) -> SampleResult:
    """Query probabilities in world 0 of ``net`` by Gibbs or MC-SAT (hidden literals only)."""
    kernel: Kernel = GibbsKernel(net) if method == "gibbs" else MCSATKernel(net)
    h = net.n_hidden
    atoms = np.where(local_atoms >= 0, local_atoms, h + 1)
    sg = np.where(local_atoms >= 0, signs, True)
    return run_chains(kernel, atoms, sg, rng, samples, burn_in, chains)


def warn_if_unmixed(result: SampleResult, method: str) -> None:
    """Warn (:class:`MLNMixingWarning`) when the chains of ``result`` did not mix."""
    if not result.mixed:
        hint = " (MC-SAT suits near-deterministic formulas)" if method == "gibbs" else ""
        warnings.warn(
            f"{method}: the chains disagree (split R-hat {result.max_rhat:.3g} > {RHAT_LIMIT}); "
            f"the marginals are unreliable, run more samples or other settings{hint}",
            MLNMixingWarning,
            stacklevel=3,
        )
