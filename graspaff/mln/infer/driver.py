"""Sampling driver: runs a kernel's chains (burn-in, then samples) and averages query indicators."""

from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from ..errors import MLNError
from .kernels import GibbsKernel, MCSATKernel
from .network import ReducedNetwork

__all__ = ["Kernel", "run_chains", "sample_marginals"]


class Kernel(Protocol):
    def init(self, rng: np.random.Generator, chains: int) -> NDArray[np.int64]: ...

    def step(self, state: NDArray[np.int64], rng: np.random.Generator) -> NDArray[np.int64]: ...

    def worlds(self, state: NDArray[np.int64]) -> NDArray[np.bool_]: ...


def run_chains(
    kernel: Kernel,
    indicator_atoms: NDArray[np.int64],
    indicator_signs: NDArray[np.bool_],
    rng: np.random.Generator,
    samples: int,
    burn_in: int,
    chains: int,
) -> NDArray[np.float64]:
    """Mean over ``chains × samples`` states of the conjunctions ``worlds[:, atoms] == signs``."""
    if samples < 1 or chains < 1 or burn_in < 0:
        raise MLNError("samples and chains must be positive, burn_in non-negative")
    state = kernel.init(rng, chains)
    for _ in range(burn_in):
        state = kernel.step(state, rng)
    total = np.zeros(indicator_atoms.shape[0])
    for _ in range(samples):
        state = kernel.step(state, rng)
        worlds = kernel.worlds(state)
        total += (worlds[:, indicator_atoms] == indicator_signs).all(-1).sum(0)
    return total / (samples * chains)


def sample_marginals(
    net: ReducedNetwork,
    local_atoms: NDArray[np.int64],
    signs: NDArray[np.bool_],
    method: str,
    rng: np.random.Generator,
    samples: int,
    burn_in: int,
    chains: int,
) -> NDArray[np.float64]:
    """Query probabilities in world 0 of ``net`` by Gibbs or MC-SAT (hidden literals only)."""
    kernel: Kernel = GibbsKernel(net) if method == "gibbs" else MCSATKernel(net)
    h = net.n_hidden
    atoms = np.where(local_atoms >= 0, local_atoms, h + 1)
    sg = np.where(local_atoms >= 0, signs, True)
    return run_chains(kernel, atoms, sg, rng, samples, burn_in, chains)
