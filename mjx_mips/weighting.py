"""Eq. 1 and the importances delta_kt the EM methods give each observation y_t^k.

The paper weighs observation (k, t) by

    delta_kt = eta_t * d_k,    eta_t = trace(Cov_k y_t^k) * MI(y_t; R)          (eq 1)

with d_k the per-trajectory weights (REPS, `mjx_mips.reps`) and MI_t the equal-frequency MI of
each timestep's values with the returns (`mjx_mips.mi`; a search measures it once per batch with
its `MISettings`, `Batch.mi_t`). This module is the one home of eq. 1 and of what is derived
from it: the reference method's delta (eta_t = 1), and the relevance e_t in [0, 1] the
per-timestep variants read off the MI profile. The EM itself (E- and M-step) is `mjx_mips.em`.

Every function takes a valid-sample mask where samples enter a statistic; invalid samples
(NaN included) carry no weight.
"""
from __future__ import annotations

import functools
from statistics import NormalDist

import jax
import jax.numpy as jnp
from jax import Array

from mjx_mips import mi as mi_lib
from mjx_mips.masking import valid_mask
from mjx_mips.numerics import at_precision


def timestep_trace_cov(Y: Array, mask: Array | None = None) -> Array:
    """trace(Cov_k(y_t^k)) at each timestep, the 1/Kv covariance of the valid samples. Y [K, T, D] -> [T].

    Its scale is irrelevant downstream: the M-step divides by sum delta, the weighted E-step by
    mean_t delta.
    """
    valid = valid_mask(mask, Y.shape[0])
    w = valid.astype(Y.dtype)[:, None, None]
    n_valid = jnp.maximum(jnp.sum(valid), 1).astype(Y.dtype)
    Yv = jnp.where(w > 0, Y, 0.0)  # invalid samples may hold NaN: keep them out of the sums
    mean = jnp.sum(Yv, axis=0) / n_valid  # [T, D]
    return jnp.sum(w * (Yv - mean) ** 2, axis=(0, 2)) / n_valid  # trace of Cov = sum of variances


def eta(Y: Array, mi_t: Array, mask: Array | None = None) -> Array:
    """eq 1: eta_t = trace(Cov_k y_t^k) * MI_t. Y [K, T, D], mi_t [T] -> [T]: high where the values
    at t both vary and tell about the reward."""
    return timestep_trace_cov(Y, mask) * mi_t


def delta_from_eta(d: Array, eta_t: Array, mask: Array | None = None) -> Array:
    """delta_kt = eta_t * d_k, zero for invalid samples. d [K], eta_t [T] -> delta [K, T]."""
    if mask is not None:
        d = jnp.where(jnp.asarray(mask, bool), d, 0.0)
    return d[:, None] * eta_t[None, :]


def reward_weighted_delta(d: Array, n_steps: int) -> Array:
    """The reference method's weights [6]: every timestep of trajectory k weighs d_k. d [K] -> [K, T]."""
    return jnp.broadcast_to(d[:, None], (d.shape[0], n_steps))


@functools.partial(jax.jit, static_argnames=("n_bins", "miller_madow"))
@at_precision("update")
def mi_weights(Y: Array, R: Array, d: Array, n_bins: int, miller_madow: bool = False,
               mask: Array | None = None) -> Array:
    """The paper's delta from scratch: MI_t of Y [K, T, D] with R [K] (`mi.timestep_mi`), eq 1's
    eta_t, delta_kt = eta_t d_k for d [K]. -> delta [K, T]."""
    valid = valid_mask(mask, Y.shape[0])
    mi_t = mi_lib.timestep_mi(Y, R, n_bins, miller_madow=miller_madow, mask=valid)
    return delta_from_eta(d, eta(Y, mi_t, valid), valid)


def relevance_score(mi_t: Array, trace_cov: Array | None, floor: float | Array = 0.0) -> Array:
    """How much timestep t's values tell about the reward, unnormalised. mi_t [T]; trace_cov [T]
    or None; floor: the MI read where there is no information (`MISettings.independence_level`)
    -> s [T] >= 0.

        s_t = max(MI_t - floor, 0) * (trace_cov_t, if given)

    With trace_cov, s_t is eq 1's eta_t (on the debiased MI); without it, the information alone,
    which does not drop where the variance has already collapsed.
    """
    score = jnp.maximum(mi_t - floor, 0.0)
    return score if trace_cov is None else score * trace_cov


def normalised(score: Array) -> Array:
    """score [T] >= 0 relative to its largest entry, in [0, 1]; all zeros when every entry is 0."""
    top = jnp.max(score)
    return jnp.where(top > 0, score / jnp.where(top > 0, top, 1.0), 0.0)


def timestep_relevance(mi_t: Array, trace_cov: Array | None, floor: float | Array = 0.0) -> Array:
    """e_t in [0, 1]: how much timestep t's values tell about the reward, relative to the most
    telling timestep of this batch (`relevance_score`, normalised). -> [T]. All zeros when no
    timestep reads above the floor.
    """
    return normalised(relevance_score(mi_t, trace_cov, floor))


def null_threshold(null: Array, alpha: float) -> Array:
    """The MI a timestep must exceed to count as telling, at family-wise false-positive rate alpha
    per batch over its T timesteps (Bonferroni: alpha / T each). null [P, T]: the batch's null
    profiles (`mi.null_profile`) -> scalar nats.

    The null of a plug-in MI is a scaled chi-square: 2 K MI ~ chi2((B - 1)^2) for each joint of
    K samples in B x B bins, and the profile sums D joints whose correlation widens the sum's
    spread. So the null values, pooled over the shifts and timesteps, are matched by their first
    two moments to g chi2(h) (g = var / (2 mean), h = 2 mean^2 / var: Satterthwaite), and the
    1 - alpha / T quantile is Wilson and Hilferty's, g h (1 - 2 / (9h) + z sqrt(2 / (9h)))^3,
    z the normal quantile. A null with no spread (every pairing reads the same) gives its mean.
    alpha is a Python number (a setting, static under jit): z, the normal's upper alpha / T
    quantile, is computed from alpha / T itself in float64 on the host. In float32, 1 - alpha / T
    is 1 for alpha / T below 3e-8 (alpha = 1e-6 over 100 timesteps), and the threshold infinite.
    """
    m0 = jnp.mean(null)
    v0 = jnp.var(null)
    n_steps = null.shape[-1]
    z = -NormalDist().inv_cdf(alpha / n_steps)
    spread = v0 > 0
    h = jnp.where(spread, 2.0 * m0**2 / jnp.where(spread, v0, 1.0), 1.0)
    c = 2.0 / (9.0 * h)
    quantile = (v0 / jnp.where(spread, 2.0 * m0, 1.0)) * h * jnp.maximum(1.0 - c + z * jnp.sqrt(c), 0.0) ** 3
    return jnp.where(spread, quantile, m0)


def evidence(mi_t: Array, null: Array, alpha: float) -> Array:
    """How far each timestep's MI [T] reads above the batch's null [P, T], in units of the test's
    critical excess: r_t = max(MI_t - mean(null), 0) / (null_threshold - mean(null)). -> [T] >= 0.
    r_t > 1 is the test's "telling" (false-positive rate alpha per batch over the T timesteps);
    r_t = 4 an excess four times what the noise can reach at that rate."""
    m0 = jnp.mean(null)
    critical = null_threshold(null, alpha) - m0
    return jnp.where(critical > 0, jnp.maximum(mi_t - m0, 0.0) / jnp.where(critical > 0, critical, 1.0),
                     jnp.where(mi_t > m0, jnp.inf, 0.0))


WEIGHT_RELEVANCES = ("mean", "max")
SUPPORT = 0.05  # a basis function's support for weight relevance "max": activation >= 5% of its peak


def weight_relevance(e_t: Array, phi: Array, n_dims: int, how: str = "mean") -> Array:
    """Each weight's relevance from the timesteps' e_t [T], phi [T, F] -> e_w [M = D * F]
    (dimension-major, every joint's weight f alike, as e_t is one profile for all joints).

        mean:  e_f = sum_t phi[t, f] e_t / sum_t phi[t, f]       (the average over its support)
        max:   e_f = max { e_t : phi[t, f] >= SUPPORT * max_t phi[t, f] }

    "max" counts a weight as relevant as the most relevant timestep it still moves noticeably:
    a weight that carries a few percent of a via-point's value must converge with it for the
    samples to hit the via-point, which an average over its own support does not make it do.
    """
    if how == "mean":
        e_f = (phi.T @ e_t) / jnp.sum(phi, axis=0)
    elif how == "max":
        support = phi >= SUPPORT * jnp.max(phi, axis=0, keepdims=True)  # [T, F]
        e_f = jnp.max(jnp.where(support, e_t[:, None], 0.0), axis=0)
    else:
        raise ValueError(f"how={how!r}: choose one of {', '.join(WEIGHT_RELEVANCES)}")
    return jnp.tile(e_f, n_dims)
