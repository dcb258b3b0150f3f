"""Valid-sample masks: which of the K samples of a batch enter a statistic.

A rollout that blew up (non-finite state) is invalid; every estimator of this library takes a
`mask [K] bool` and keeps invalid samples out of its sums, whatever values (NaN included) they hold.
"""
from __future__ import annotations

import jax.numpy as jnp
from jax import Array


def valid_mask(mask: Array | None, n: int) -> Array:
    """mask as a bool array [n], all True when mask is None."""
    return jnp.ones((n,), bool) if mask is None else jnp.asarray(mask, bool)


def masked_mean(x: Array, valid: Array, n_valid: Array | None = None) -> Array:
    """Mean of x [K] over the valid samples; 0 when there are none. n_valid: their count, if known."""
    if n_valid is None:
        n_valid = jnp.maximum(jnp.sum(valid), 1)
    return jnp.sum(jnp.where(valid, x, 0.0)) / n_valid
