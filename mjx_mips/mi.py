"""Mutual information between trajectory values and episode rewards, by equal-frequency bins.

The paper (Sec. 2.1) discretises both variables into bins holding the same number of points and
uses the discrete (plug-in) MI. Rank-based bins make the estimate invariant to any strictly
monotone transform of either variable, so outliers and non-linear reward scales do not matter.

Binning rule (K valid samples, B bins): bin = floor(rank * B / K), rank in 0..K-1 from a stable
sort, so ties are broken by sample index. With K divisible by B every bin holds exactly K/B points
and each marginal entropy is exactly log B; the estimator then only measures how the joint
histogram departs from uniform-times-uniform.

Masks: `mask [K] bool` marks the valid samples (e.g. rollouts that did not diverge). Invalid
samples are ranked after every valid one, so they never shift a valid sample's rank, and they
carry zero weight in the histogram; their values may be anything, NaN included.

All functions are jittable and vmappable; `n_bins` must be a static Python int. The public
entry points are jit-decorated (static arguments named there) so that eager calls compile once
instead of dispatching op by op; inside an outer jit they are simply inlined.
"""
from __future__ import annotations

import dataclasses
import functools
import operator
from typing import Union

import jax
import jax.numpy as jnp
from jax import Array

from mjx_mips.masking import valid_mask
from mjx_mips.numerics import at_precision
from mjx_mips.validation import ConfigError, Settings, boolean, integer_or_auto, setting

_REDUCTIONS = ("sum", "mean", "max")


def _check_n_bins(n_bins: int) -> None:
    # The histogram's shape depends on n_bins, so it must be a Python (or NumPy) integer.
    try:
        ok = operator.index(n_bins) >= 1
    except TypeError:
        ok = False
    if not ok:
        raise ValueError(f"n_bins={n_bins!r}: must be a static integer >= 1")


def equal_frequency_bins(x: Array, n_bins: int, mask: Array | None = None) -> Array:
    """Rank-based equal-frequency bin index of each sample. x [K], mask [K] bool -> [K] int32.

    bin = floor(rank * n_bins / Kv) with rank the stable rank among the Kv valid samples.
    Invalid samples get an arbitrary bin in [0, n_bins); callers must give them zero weight.
    """
    _check_n_bins(n_bins)
    valid = valid_mask(mask, x.shape[0])
    # One stable sort on the key (invalid, value), carrying the sample index: valid samples come
    # first in value order with ties in index order, invalid ones (any value, NaN included) last.
    index = jnp.arange(x.shape[0], dtype=jnp.int32)
    order = jax.lax.sort((~valid, x, index), num_keys=2, is_stable=True)[2]
    # The inverse permutation is each sample's rank: a scatter, exact and O(K) (it equals the
    # argsort of `order`, the "argsort of argsort").
    rank = jnp.zeros_like(order).at[order].set(index)
    n_valid = jnp.maximum(jnp.sum(valid, dtype=jnp.int32), 1)
    # Integer arithmetic: floor(rank * B / Kv) exactly, no float rounding at bin edges.
    # rank * B < K * B stays far below 2**31 for any realistic K.
    return jnp.minimum((rank * n_bins) // n_valid, n_bins - 1)


def _xlogy_ratio(p: Array, q: Array) -> Array:
    """p * log(p / q) elementwise with 0 log 0 = 0 (and no NaN where p == 0)."""
    pos = p > 0
    return jnp.where(pos, p * (jnp.log(jnp.where(pos, p, 1.0)) - jnp.log(jnp.where(pos, q, 1.0))), 0.0)


def mi_from_bins(
    bx: Array, by: Array, n_bins: int, mask: Array | None = None, miller_madow: bool = False
) -> Array:
    """Plug-in MI (nats) of two binned samples. bx [K], by [K] int in [0, n_bins), mask [K] -> scalar.

    The joint histogram is a one-hot matmul: [B, K] @ [K, B]. Its entries are integer counts of
    0/1 products, exact in float32 (and under TF32/bf16 matmul inputs) up to 2**24 samples.

    miller_madow adds (m_x + m_y - m_xy - 1) / (2 Kv), m = number of non-empty cells: the
    first-order bias (m - 1) / (2 Kv) of each plug-in entropy, combined as MI = H_x + H_y - H_xy.
    Plug-in MI is biased upwards (about (B-1)^2 / (2 Kv) for independent variables), so the
    correction is negative in practice; the result is clipped to [0, log B]. The upper clip
    matters only near perfect dependence, where m_xy = m_x = m_y = B makes the correction
    +(B - 1) / (2 Kv): no estimate of the MI of two B-valued variables can exceed log B.
    """
    _check_n_bins(n_bins)
    valid = valid_mask(mask, bx.shape[0])
    w = valid.astype(jnp.float32)
    n = jnp.maximum(jnp.sum(w), 1.0)
    ox = jax.nn.one_hot(bx, n_bins, dtype=jnp.float32) * w[:, None]
    oy = jax.nn.one_hot(by, n_bins, dtype=jnp.float32)
    joint = ox.T @ oy  # [B, B] counts
    cx = jnp.sum(joint, axis=1)
    cy = jnp.sum(joint, axis=0)
    pxy = joint / n
    mi = jnp.sum(_xlogy_ratio(pxy, (cx[:, None] / n) * (cy[None, :] / n)))
    if miller_madow:
        m_x = jnp.sum(cx > 0)
        m_y = jnp.sum(cy > 0)
        m_xy = jnp.sum(joint > 0)
        mi = mi + (m_x + m_y - m_xy - 1).astype(mi.dtype) / (2.0 * n)
    # Without the correction the clip only absorbs rounding (a few ulp either side).
    return jnp.clip(mi, 0.0, jnp.log(jnp.asarray(n_bins, mi.dtype)))


@functools.partial(jax.jit, static_argnames=("n_bins", "miller_madow"))
@at_precision("mi")
def binned_mi(
    x: Array, y: Array, n_bins: int, miller_madow: bool = False, mask: Array | None = None
) -> Array:
    """MI (nats) between x [K] and y [K] with equal-frequency bins. mask [K] bool -> scalar in [0, log n_bins]."""
    bx = equal_frequency_bins(x, n_bins, mask)
    by = equal_frequency_bins(y, n_bins, mask)
    return mi_from_bins(bx, by, n_bins, mask, miller_madow)


def _reduce_joints(mi: Array, reduce: str) -> Array:
    """[..., T, D] per-joint MI -> [..., T] by `reduce` (see timestep_mi)."""
    if reduce == "sum":
        return jnp.sum(mi, axis=-1)
    if reduce == "mean":
        return jnp.mean(mi, axis=-1)
    return jnp.max(mi, axis=-1)


def _column_bins(Y: Array, n_bins: int, mask: Array | None) -> Array:
    """Equal-frequency bins of every (t, d) column of Y [K, T, D]. -> [T * D, K]."""
    K, T, D = Y.shape
    return jax.vmap(lambda x: equal_frequency_bins(x, n_bins, mask), in_axes=1)(Y.reshape(K, T * D))


def _check_reduce(reduce: str) -> None:
    if reduce not in _REDUCTIONS:
        raise ValueError(f"reduce={reduce!r}: must be one of {_REDUCTIONS}")


@functools.partial(jax.jit, static_argnames=("n_bins", "reduce", "miller_madow"))
@at_precision("mi")
def timestep_mi(
    Y: Array,
    R: Array,
    n_bins: int,
    reduce: str = "sum",
    miller_madow: bool = False,
    mask: Array | None = None,
) -> Array:
    """MI between each timestep's values and the episode reward. Y [K, T, D], R [K] -> [T] nats.

    MI is computed per dimension, MI(y_{t,d}; R), then reduced over D:
    - "sum" (default, docs/method.md): total reward information carried by the D coordinates, counted
      as if they were separate channels. It over-counts information shared between correlated
      joints, but it needs no D-dimensional joint histogram (whose cells grow as B^D and empty
      out at realistic K) and a timestep where any joint matters gets a large weight.
    - "mean": the same profile divided by D (the scale is irrelevant to the EM, which normalises
      delta; it keeps values comparable across tasks with different D).
    - "max": the single most informative joint at each timestep.
    """
    _check_reduce(reduce)
    K, T, D = Y.shape
    by = equal_frequency_bins(R, n_bins, mask)  # the reward is binned once, shared by all (t, d)
    mi = jax.vmap(lambda bx: mi_from_bins(bx, by, n_bins, mask, miller_madow))(_column_bins(Y, n_bins, mask))
    return _reduce_joints(mi.reshape(T, D), reduce)


NULL_SHIFTS = 8  # pairings of each batch's null profile (`null_profile`)


def shifted_partners(mask: Array, shift: Array) -> Array:
    """The sample each sample is paired with when the valid samples are shifted cyclically by
    `shift` places (in index order). mask [K] bool, shift int -> [K] int32 indices of valid
    samples; for an invalid sample, any index (it carries no weight)."""
    valid = jnp.asarray(mask, bool)
    n_valid = jnp.maximum(jnp.sum(valid, dtype=jnp.int32), 1)
    index = jnp.arange(valid.shape[0], dtype=jnp.int32)
    valid_first = jax.lax.sort((~valid, index), num_keys=1, is_stable=True)[1]  # valid ones first, in index order
    place = jnp.cumsum(valid, dtype=jnp.int32) - 1  # each valid sample's place among the valid ones
    return valid_first[(place + shift) % n_valid]


@functools.partial(jax.jit, static_argnames=("n_bins", "n_shifts", "reduce", "miller_madow"))
@at_precision("mi")
def null_profile(
    Y: Array,
    R: Array,
    n_bins: int,
    n_shifts: int = NULL_SHIFTS,
    reduce: str = "sum",
    miller_madow: bool = False,
    mask: Array | None = None,
) -> Array:
    """What `timestep_mi` reads on this batch when the values and the rewards are independent: the
    profile with each sample's reward replaced by that of the sample `shift` places further on
    among the valid ones, for n_shifts shifts spread evenly over the batch (round(j Kv / (P + 1)),
    j = 1 .. P). Y [K, T, D], R [K] -> [P, T] nats.

    The samples of a batch are independent draws, so pairing y_t of one with the reward of
    another is a draw from the null (y_t and R independent) with the batch's own K, bins, joints
    and their correlations, masked samples and ties: a permutation null, deterministic. The binned
    values are the profile's own (one sort per column, shared); each shift costs only histograms.
    """
    _check_reduce(reduce)
    K, T, D = Y.shape
    valid = valid_mask(mask, K)
    n_valid = jnp.maximum(jnp.sum(valid, dtype=jnp.int32), 1)
    by = equal_frequency_bins(R, n_bins, valid)
    bins_x = _column_bins(Y, n_bins, valid)
    shifts = (jnp.arange(1, n_shifts + 1, dtype=jnp.int32) * n_valid) // (n_shifts + 1)

    def one(shift):
        by_shifted = by[shifted_partners(valid, shift)]
        mi = jax.vmap(lambda bx: mi_from_bins(bx, by_shifted, n_bins, valid, miller_madow))(bins_x)
        return _reduce_joints(mi.reshape(T, D), reduce)

    return jax.lax.map(one, shifts)


# --------------------------------------------------------------------------- the estimator's settings


def independence_bias(n_bins: int, batch: int) -> float:
    """The plug-in MI's first-order bias for independent variables, (B - 1)^2 / (2K) nats
    (each of the three plug-in entropies is biased by -(cells - 1) / (2K))."""
    return (n_bins - 1) ** 2 / (2.0 * batch)


def auto_n_bins(batch: int) -> int:
    """round(K^(1/4)) clipped to [4, 16] and to K // 2 (4 up to K ~ 1000, 8 at 4096, 11 at 16384).

    Measured (results/mi_estimator.md): fewer bins tell an informative timestep from an
    uninformative one best at every K (the spread of the estimate grows with B), more bins
    resolve strong dependencies better once K is large; K^(1/4) keeps the plug-in bias
    (B - 1)^2 / (2K) ~ 1 / (2 sqrt K) vanishing and the bins few.
    """
    return min(max(4, min(16, round(batch ** 0.25))), batch // 2)


@dataclasses.dataclass(frozen=True)
class MISettings(Settings):
    """The MI estimator of eq 1 (`timestep_mi`), as every method and the metrics use it."""

    n_bins: Union[int, str] = setting("auto", "equal-frequency bins; auto: round(K^(1/4)) in [4, 16]", integer_or_auto(2))
    miller_madow: bool = setting(False, "Miller-Madow bias correction of the plug-in MI", boolean)

    def bins(self, batch: int) -> int:
        """n_bins for K = batch samples. Raises ConfigError unless 2 <= n_bins <= K / 2 (every bin
        holds at least two samples)."""
        if self.n_bins == "auto":
            if batch < 4:
                raise ConfigError("batch", batch, "must be >= 4 for the MI's equal-frequency bins (2 bins of 2 samples)")
            return auto_n_bins(batch)
        if not 2 <= self.n_bins <= batch // 2:
            raise ConfigError("n_bins", self.n_bins, f"must be between 2 and batch/2 = {batch // 2}")
        return self.n_bins

    def profile(self, Y: Array, R: Array, mask: Array | None = None) -> Array:
        """MI_t between each timestep's values and the rewards. Y [K, T, D], R [K] -> [T] nats."""
        return timestep_mi(Y, R, self.bins(Y.shape[0]), miller_madow=self.miller_madow, mask=mask)

    def null(self, Y: Array, R: Array, mask: Array | None = None) -> Array:
        """`null_profile` of Y [K, T, D] and R [K] with this estimator. -> [NULL_SHIFTS, T] nats."""
        return null_profile(Y, R, self.bins(Y.shape[0]), miller_madow=self.miller_madow, mask=mask)

    def independence_level(self, batch: int, n_dims: int) -> float:
        """What `profile` reads, in expectation, where the values carry no information about the
        reward: n_dims * (B - 1)^2 / (2K) nats for the plug-in estimate (its first-order bias,
        summed over the D joints), 0 with the Miller-Madow correction, which removes that term."""
        if self.miller_madow:
            return 0.0
        return n_dims * independence_bias(self.bins(batch), batch)
