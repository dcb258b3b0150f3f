"""Episodic Relative Entropy Policy Search (Peters et al. 2010): rewards -> sample weights.

REPS picks the sample distribution d maximising E_d[R] subject to KL(d || uniform) <= epsilon.
Its solution is an exponential tilt, d_k = softmax(R_k / eta), with the temperature eta the
minimiser of the convex dual

    g(eta) = eta * epsilon + eta * log mean_k exp(R_k / eta).

Differentiating, g'(eta) = epsilon - KL(d_eta || uniform): the dual is stationary exactly where
the KL bound is tight. The KL falls monotonically from log(K / #maximisers) (eta -> 0, all mass on
the best samples) to 0 (eta -> inf, uniform), with d KL / d log(eta) = -Var_d(R / eta). So we solve
the 1-D equation KL(log eta) = epsilon: bisection in log eta over a bracket that provably contains
the root, then a few Newton steps kept inside the final bracket (these only matter in float64;
in float32 the bisection already reaches the resolution of log eta).

Scale invariance: the solver works on a = (R - max R) / (max R - min R) in [-1, 0], so its bracket
and tolerances mean the same thing for any reward units; eta is returned in the units of R.

Masks: `mask [K] bool` marks valid samples. Invalid ones get d = 0 and are excluded from the mean,
the KL (against the uniform distribution over the Kv valid samples) and the reward range; their
reward values may be anything, NaN included.
"""
from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
from jax import Array

from mjx_mips.masking import masked_mean, valid_mask
from mjx_mips.numerics import at_precision

# Lower end of the bracket, in units of the reward range. At this temperature a sample whose
# reward is 1e-5 of the range below the best has weight e^-10 relative to it: rewards closer to
# the maximum than that count as ties when epsilon approaches the maximal KL.
_ETA_LO = 1e-6
# epsilon is floored here only to keep the upper bracket end finite (1 / sqrt(8 * 1e-12) ~ 3.5e5).
_EPS_FLOOR = 1e-12


@jax.jit
@at_precision("reps")
def kl_to_uniform(d: Array, mask: Array | None = None) -> Array:
    """KL(d || uniform over the valid samples) in nats. d [K] (sums to 1), mask [K] bool -> scalar.

    Terms with d_k = 0 contribute 0; invalid samples are ignored (they should carry d_k = 0).
    """
    valid = valid_mask(mask, d.shape[0])
    n_valid = jnp.maximum(jnp.sum(valid), 1).astype(d.dtype)
    pos = valid & (d > 0)
    safe = jnp.where(pos, d, 1.0)
    return jnp.sum(jnp.where(pos, d * (jnp.log(safe) + jnp.log(n_valid)), 0.0))


def _log_mean_exp(s: Array, valid: Array, n_valid: Array) -> Array:
    """log mean_k exp(s_k) over valid k, for s <= 0 with max(s) = 0 over the valid samples. [K] -> scalar."""
    return jax.nn.logsumexp(jnp.where(valid, s, -jnp.inf)) - jnp.log(n_valid)


@jax.jit
@at_precision("reps")
def reps_dual(eta: Array, R: Array, epsilon: float | Array, mask: Array | None = None) -> Array:
    """The REPS dual g(eta) = eta * epsilon + eta * log mean_k exp(R_k / eta). eta > 0, R [K] -> scalar.

    Evaluated as max R + eta * (epsilon + log mean exp((R - max R) / eta)) so that exp never
    overflows, whatever the reward offset.
    """
    valid = valid_mask(mask, R.shape[0])
    n_valid = jnp.maximum(jnp.sum(valid), 1).astype(R.dtype)
    r_max = jnp.max(jnp.where(valid, R, -jnp.inf))
    s = jnp.where(valid, (R - r_max) / eta, 0.0)
    return r_max + eta * (epsilon + _log_mean_exp(s, valid, n_valid))


def _tilt_stats(a: Array, valid: Array, n_valid: Array, log_eta: Array):
    """Softmax weights, KL to uniform and Var_d of s = a / eta at temperature exp(log_eta).

    a [K] in [-1, 0] with max 0 over valid samples. -> (d [K], kl, var).

    KL = E_d[s] - log mean exp(s). Both terms are shift-invariant, so they are evaluated on s
    centred by its uniform mean; for eta >= 1 (|s| <= 1) the log-mean-exp uses log1p(mean expm1),
    which keeps the KL accurate to ~1e-7 * eta / Var(a) relative even for small epsilon, where
    the plain form would lose ~1e-7 * log K absolute to cancellation.
    """
    s = jnp.where(valid, a * jnp.exp(-log_eta), 0.0)
    d = jnp.where(valid, jax.nn.softmax(jnp.where(valid, s, -jnp.inf)), 0.0)
    c = masked_mean(s, valid, n_valid)
    sc = jnp.where(valid, s - c, 0.0)
    lme_small = jnp.log1p(masked_mean(jnp.expm1(sc), valid, n_valid))
    lme_large = _log_mean_exp(s, valid, n_valid) - c
    lme = jnp.where(log_eta >= 0.0, lme_small, lme_large)
    mean_d = jnp.sum(d * sc)
    kl = jnp.maximum(mean_d - lme, 0.0)
    var = jnp.sum(d * (sc - mean_d) ** 2)
    return d, kl, var


@functools.partial(jax.jit, static_argnames=("n_bisect", "n_newton"))
@at_precision("reps")
def reps_weights(
    R: Array,
    epsilon: float | Array,
    mask: Array | None = None,
    n_bisect: int = 32,
    n_newton: int = 3,
) -> tuple[Array, Array]:
    """REPS sample weights. R [K], epsilon > 0 (nats), mask [K] bool -> (d [K], eta scalar).

    d = softmax(R / eta) over the valid samples (0 elsewhere), sums to 1, and KL(d || uniform)
    = epsilon wherever the rewards allow. Limits:
    - epsilon >= log(Kv / #maximisers), the largest KL any tilt reaches: d is the limit, uniform
      over the maximisers of R, and eta is the bottom of the bracket (1e-6 * reward range);
    - all valid rewards equal: the same rule gives the uniform d (the maximal KL is 0), with
      eta = 1e-6 (the range is taken as 1).
    n_bisect, n_newton: static iteration counts (the bracket spans < 27 nats of log eta, so 32
    halvings leave < 1e-8).
    """
    valid = valid_mask(mask, R.shape[0])
    n_valid_i = jnp.maximum(jnp.sum(valid, dtype=jnp.int32), 1)
    n_valid = n_valid_i.astype(R.dtype)
    eps = jnp.maximum(jnp.asarray(epsilon, R.dtype), _EPS_FLOOR)

    r_max = jnp.max(jnp.where(valid, R, -jnp.inf))
    r_min = jnp.min(jnp.where(valid, R, jnp.inf))
    span = r_max - r_min
    scale = jnp.where(span > 0, span, 1.0)  # also covers "no valid sample" (span = -inf)
    a = jnp.where(valid, (R - r_max) / scale, 0.0)

    is_max = valid & (R == r_max)
    n_max = jnp.maximum(jnp.sum(is_max), 1).astype(R.dtype)
    kl_max = jnp.log(n_valid) - jnp.log(n_max)

    # Bracket in log(eta / scale). KL(eta) <= 1 / (8 eta^2) for rewards of range 1 (the tilted
    # variance is at most 1/4, Popoviciu), so KL(hi) <= epsilon: the root lies below hi.
    log_lo = jnp.log(jnp.asarray(_ETA_LO, R.dtype))
    log_hi = jnp.maximum(-0.5 * jnp.log(8.0 * eps), log_lo + 1.0)

    def kl_minus_eps(log_eta):
        return _tilt_stats(a, valid, n_valid, log_eta)[1] - eps

    def bisect(_, bracket):
        lo, hi = bracket
        mid = 0.5 * (lo + hi)
        too_peaked = kl_minus_eps(mid) > 0  # KL falls with eta: the root is above mid
        return jnp.where(too_peaked, mid, lo), jnp.where(too_peaked, hi, mid)

    lo, hi = jax.lax.fori_loop(0, n_bisect, bisect, (log_lo, log_hi))

    def newton(_, state):
        x, lo, hi = state
        _, kl, var = _tilt_stats(a, valid, n_valid, x)
        f = kl - eps
        lo = jnp.where(f > 0, x, lo)
        hi = jnp.where(f > 0, hi, x)
        # f' = dKL/dlog(eta) = -Var_d(R / eta), so the Newton step is +f / Var.
        step = f / jnp.maximum(var, jnp.finfo(R.dtype).tiny)
        x_new = x + step
        inside = (x_new > lo) & (x_new < hi) & jnp.isfinite(x_new)
        return jnp.where(inside, x_new, 0.5 * (lo + hi)), lo, hi

    log_eta, _, _ = jax.lax.fori_loop(0, n_newton, newton, (0.5 * (lo + hi), lo, hi))

    d, _, _ = _tilt_stats(a, valid, n_valid, log_eta)
    at_limit = eps >= kl_max
    d_limit = jnp.where(is_max, 1.0 / n_max, 0.0)
    d = jnp.where(at_limit, d_limit, d)
    eta = jnp.exp(jnp.where(at_limit, log_lo, log_eta)) * scale
    return d.astype(R.dtype), eta.astype(R.dtype)
