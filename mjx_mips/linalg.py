"""Small linear-algebra helpers shared by the ProMP and the EM: keeping covariances SPD.

Every covariance this library returns goes through `make_spd`, so downstream Cholesky
factorisations never see an indefinite or asymmetric matrix, whatever (finite) data came in.
"""
from __future__ import annotations

import jax.numpy as jnp
from jax import Array


def symmetrize(S: Array) -> Array:
    """(S + S^T) / 2 over the last two axes. S: [..., N, N]."""
    return 0.5 * (S + jnp.swapaxes(S, -1, -2))


MIN_EIG = 1e-8  # the absolute eigenvalue floor of every covariance
REL_EIG = 1e-6  # ... and the relative one: the resolution of a float32 covariance, relative to its mean variance


def eigen_floor(S: Array, min_eig: float = MIN_EIG, rel_eig: float = REL_EIG, n: Array | int | None = None) -> Array:
    """The smallest eigenvalue a covariance S [..., N, N] is trusted with: max(min_eig, rel_eig *
    trace(S) / n), n = N unless given (the size of a block held inside S). -> [...]."""
    n = S.shape[-1] if n is None else n
    scale = jnp.trace(S, axis1=-2, axis2=-1) / jnp.maximum(n, 1)
    return jnp.maximum(min_eig, rel_eig * jnp.abs(scale))


def matrix_function(S: Array, f) -> Array:
    """f applied to the eigenvalues of the symmetric S [..., N, N]: V f(L) V^T. Unique whatever
    basis eigh picks inside a repeated eigenvalue (a block-diagonal S gives the blocks' f)."""
    evals, evecs = jnp.linalg.eigh(symmetrize(S))
    return symmetrize((evecs * f(evals)[..., None, :]) @ jnp.swapaxes(evecs, -1, -2))


def make_spd(S: Array, min_eig: float = MIN_EIG, rel_eig: float = REL_EIG) -> Array:
    """Nearest symmetric matrix with every eigenvalue >= floor. S: [..., N, N] -> [..., N, N].

    floor = `eigen_floor(S)` = max(min_eig, rel_eig * trace(S) / N): an absolute floor for
    near-zero matrices and a relative one so that badly conditioned but large covariances stay
    factorisable in float32. An eigenvalue clip (rather than adding jitter) leaves a
    well-conditioned matrix untouched.
    """
    floor = eigen_floor(S, min_eig, rel_eig)
    return matrix_function(S, lambda evals: jnp.maximum(evals, floor[..., None]))
