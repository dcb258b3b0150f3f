"""Equal-frequency MI against a float64 NumPy oracle.

Tolerances: the histogram counts are exact integers in float32, so the only error is the float32
evaluation of sum p log(p / (p_x p_y)) over <= B^2 cells: atol 1e-5 nats covers it with margin.
"""
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mjx_mips import mi, oracles

ATOL = 1e-5


def test_bins_are_equal_frequency_and_ties_break_by_index():
    x = jnp.array([3.0, 1.0, 3.0, 2.0, 3.0, 0.0])
    b = np.asarray(mi.equal_frequency_bins(x, 3))
    # stable ranks: 0.0->0, 1.0->1, 2.0->2, the three 3.0 in index order -> 3, 4, 5
    np.testing.assert_array_equal(b, [1, 0, 2, 1, 2, 0])
    np.testing.assert_array_equal(np.bincount(b, minlength=3), [2, 2, 2])


@pytest.mark.parametrize("K,B", [(600, 6), (97, 5)])  # K divisible by B or not
def test_matches_numpy_oracle(K, B):
    rng = np.random.default_rng(K)
    x = rng.normal(size=K)
    y = np.sin(3 * x) + 0.5 * rng.normal(size=K)
    yi = np.round(2 * y)  # heavy ties
    for a, b in [(x, y), (x, yi), (yi, np.round(x))]:
        for mm in (False, True):
            got = float(mi.binned_mi(jnp.asarray(a), jnp.asarray(b), B, miller_madow=mm))
            assert got == pytest.approx(oracles.mutual_information(a, b, B, mm), abs=ATOL)


@pytest.mark.parametrize("B", [2, 6])
def test_monotone_function_has_mi_log_bins(B):
    rng = np.random.default_rng(B)
    K = 600  # divisible by B: every bin holds K / B points
    x = rng.normal(size=K)
    for y in (np.exp(x), -(x**3), 2 * x + 7):
        got = float(mi.binned_mi(jnp.asarray(x), jnp.asarray(y), B))
        assert got == pytest.approx(np.log(B), abs=ATOL)
        # Miller-Madow would add (B - 1) / (2K) here; no MI of B-valued variables exceeds log B.
        got = float(mi.binned_mi(jnp.asarray(x), jnp.asarray(y), B, miller_madow=True))
        assert got == pytest.approx(np.log(B), abs=ATOL)


def test_independent_samples_near_zero_and_miller_madow_closer():
    K, B = 600, 6
    plug, corr = [], []
    for seed in range(8):
        rng = np.random.default_rng(100 + seed)
        x, y = jnp.asarray(rng.normal(size=K)), jnp.asarray(rng.normal(size=K))
        plug.append(float(mi.binned_mi(x, y, B)))
        corr.append(float(mi.binned_mi(x, y, B, miller_madow=True)))
    plug, corr = np.array(plug), np.array(corr)
    # Plug-in bias under independence ~ (B-1)^2 / (2K) = 0.021 nats, sd ~ sqrt(2 * 25) / (2K) = 0.006.
    assert np.all(plug < 0.05)
    assert np.all(corr <= plug)
    assert abs(corr.mean()) < 0.3 * plug.mean()
    assert np.all(corr >= 0)


@settings(max_examples=40, deadline=None)
@given(
    # No subnormals: XLA on CPU flushes them to zero, so -1e-42 and 0.0 tie there and not in NumPy.
    x=arrays(np.float32, 97, elements=st.floats(-1e3, 1e3, width=32, allow_subnormal=False)),
    y=arrays(np.float32, 97, elements=st.integers(-3, 3).map(float)),
    mm=st.booleans(),
)
def test_mi_in_range_and_equals_oracle(x, y, mm):
    B = 5
    got = float(mi.binned_mi(jnp.asarray(x), jnp.asarray(y), B, miller_madow=mm))
    assert -1e-7 <= got <= np.log(B) + ATOL
    assert got == pytest.approx(oracles.mutual_information(x, y, B, mm), abs=ATOL)


def test_mask_equals_subset_and_ignores_masked_values():
    rng = np.random.default_rng(7)
    K, B = 600, 6
    x = rng.normal(size=K)
    y = x + rng.normal(size=K)
    mask = rng.random(K) < 0.7
    x_bad = np.where(mask, x, np.nan)
    y_bad = np.where(mask, y, -np.inf)
    for mm in (False, True):
        want = oracles.mutual_information(x[mask], y[mask], B, mm)  # the subset alone, K = mask.sum()
        got = float(mi.binned_mi(jnp.asarray(x_bad), jnp.asarray(y_bad), B, miller_madow=mm, mask=jnp.asarray(mask)))
        assert got == pytest.approx(want, abs=ATOL)


def test_timestep_mi_equals_per_column_oracle_and_reductions():
    rng = np.random.default_rng(8)
    K, T, D, B = 400, 7, 3, 5
    R = rng.normal(size=K)
    Y = rng.normal(size=(K, T, D)) + np.linspace(0, 2, T)[None, :, None] * R[:, None, None]
    mask = rng.random(K) < 0.8
    per = np.array([[oracles.mutual_information(Y[mask, t, d], R[mask], B) for d in range(D)] for t in range(T)])
    Yj, Rj, mj = jnp.asarray(Y), jnp.asarray(R), jnp.asarray(mask)
    for reduce, f in (("sum", np.sum), ("mean", np.mean), ("max", np.max)):
        got = np.asarray(mi.timestep_mi(Yj, Rj, B, reduce=reduce, mask=mj))
        np.testing.assert_allclose(got, f(per, axis=1), atol=ATOL * D)
    assert np.asarray(mi.timestep_mi(Yj, Rj, B, mask=mj)).shape == (T,)
    with pytest.raises(ValueError, match="reduce='median'"):
        mi.timestep_mi(Yj, Rj, B, reduce="median")
    with pytest.raises(ValueError, match="n_bins"):
        mi.binned_mi(Rj, Rj, 0)


def test_jit_and_vmap():
    rng = np.random.default_rng(9)
    K, T, D, B = 128, 5, 2, 4
    Y = jnp.asarray(rng.normal(size=(3, K, T, D)))
    R = jnp.asarray(rng.normal(size=(3, K)))
    mask = jnp.asarray(rng.random((3, K)) < 0.9)
    f = jax.jit(mi.timestep_mi, static_argnames=("n_bins", "reduce", "miller_madow"))
    batched = jax.vmap(lambda y, r, m: f(y, r, n_bins=B, mask=m))(Y, R, mask)
    loop = np.stack([np.asarray(mi.timestep_mi(Y[i], R[i], B, mask=mask[i])) for i in range(3)])
    np.testing.assert_allclose(np.asarray(batched), loop, atol=1e-6)


def test_the_estimator_study_truths():
    """mjx_mips.analysis.mi_estimator.binned_truth, the exact binned MI: 0 for independent variables, rising with B towards
    the continuous MI -log(1 - rho^2)/2 (an equal-frequency discretisation can only lose information)."""
    import math

    from mjx_mips.analysis.mi_estimator import binned_truth

    assert abs(binned_truth(0.0, 4)) < 1e-9
    cont = -0.5 * math.log(1 - 0.5**2)
    b4, b8, b16 = (binned_truth(0.5, B) for B in (4, 8, 16))
    assert 0 < b4 < b8 < b16 < cont
    assert cont - b16 < 0.02  # close at 16 bins


def test_the_estimator_studys_separation_is_the_mean_gap_in_spreads_and_na_without_a_spread():
    """separation_table's cell: (mean at hi - mean at lo) / std at lo per estimator, and "n/a"
    (not inf or nan) where lo's estimates all agreed, as a few reps of the same bins can."""
    from mjx_mips.analysis.mi_estimator import BINS, KS, separation_table

    stats = {(K, B, rho, mm): (0.0, 0.0) for K in KS for B in BINS for rho in (0.0, 0.5) for mm in (False, True)}
    stats[(KS[0], BINS[0], 0.5, False)] = (0.3, 0.1)
    stats[(KS[0], BINS[0], 0.0, False)] = (0.1, 0.04)  # (0.3 - 0.1) / 0.04 = 5.0
    lines = separation_table(stats, 0.5, 0.0)
    first = next(line for line in lines if line.startswith(f"| {KS[0]} |"))
    assert first.split(" | ")[1] == "5.0 \\| n/a"
    assert not any("inf" in line or "nan" in line for line in lines)


# --------------------------------------------------------------------------- the null profile
def test_shifted_partners_pair_each_valid_sample_with_another_valid_one():
    rng = np.random.default_rng(3)
    mask = rng.uniform(size=50) > 0.3
    valid = np.flatnonzero(mask)
    for shift in (1, 7, len(valid) - 1):
        partner = np.asarray(mi.shifted_partners(jnp.asarray(mask), shift))[valid]
        # the valid samples, shifted cyclically in index order: a permutation of them without fixed points
        np.testing.assert_array_equal(partner, np.roll(valid, -shift))
        assert np.all(partner != valid)


def test_null_profile_is_the_profile_of_each_pairing_by_the_oracle():
    """Each null profile is timestep_mi's with the rewards of the samples shifted places further on
    (among the valid ones), by the float64 oracle; the shifts are round(j Kv / (P + 1))."""
    rng = np.random.default_rng(4)
    K, T, D, B = 90, 3, 2, 3
    Y = rng.normal(size=(K, T, D))
    R = Y[:, 1, 0] + 0.3 * rng.normal(size=K)  # timestep 1 tells
    mask = rng.uniform(size=K) > 0.1
    null = np.asarray(mi.null_profile(jnp.asarray(Y, jnp.float32), jnp.asarray(R, jnp.float32), B, n_shifts=4, mask=jnp.asarray(mask)))
    valid = np.flatnonzero(mask)
    Yv, Rv = Y[valid].astype(np.float32), R[valid].astype(np.float32)
    for j in range(4):
        shift = (j + 1) * len(valid) // 5
        Rs = np.roll(Rv, -shift)
        want = [sum(oracles.mutual_information(Yv[:, t, d], Rs, B) for d in range(D)) for t in range(T)]
        np.testing.assert_allclose(null[j], want, atol=ATOL)
    profile = np.asarray(mi.timestep_mi(jnp.asarray(Y, jnp.float32), jnp.asarray(R, jnp.float32), B, mask=jnp.asarray(mask)))
    assert profile[1] > 4 * null[:, 1].max()  # the telling timestep reads far above its null


def test_null_threshold_is_the_chi_square_quantile_and_its_test_holds_its_rate():
    """On independent data, 2 K MI ~ chi2((B - 1)^2) per joint, so the family-wise threshold at
    alpha over T timesteps of D independent joints is chi2_{1 - alpha/T}(D (B-1)^2) / 2K (to the
    asymptotics' few percent), and over 60 batches the share with any timestep over it is alpha
    within the binomial's 3 sigma."""
    from scipy import stats

    from mjx_mips import weighting

    rng = np.random.default_rng(5)
    K, T, D, B, alpha, n = 512, 20, 3, 4, 0.05, 60
    hits, thresholds = 0, []
    for _ in range(n):
        Y = jnp.asarray(rng.normal(size=(K, T, D)), jnp.float32)
        R = jnp.asarray(rng.normal(size=K), jnp.float32)
        q = float(weighting.null_threshold(mi.null_profile(Y, R, B), alpha))
        thresholds.append(q)
        hits += int(np.any(np.asarray(mi.timestep_mi(Y, R, B)) > q))
    want = stats.chi2.ppf(1 - alpha / T, D * (B - 1) ** 2) / (2 * K)
    assert np.mean(thresholds) == pytest.approx(want, rel=0.05)
    assert abs(hits / n - alpha) <= 3 * np.sqrt(alpha * (1 - alpha) / n)
    # evidence: 0 at the null's mean, 1 at the threshold
    null = mi.null_profile(Y, R, B)
    m0, q = float(jnp.mean(null)), float(weighting.null_threshold(null, alpha))
    r = np.asarray(weighting.evidence(jnp.asarray([m0 - 0.01, m0, q, 2 * q - m0]), null, alpha))
    np.testing.assert_allclose(r, [0, 0, 1, 2], atol=1e-5)


@pytest.mark.parametrize("alpha", [0.05, 1e-6, 1e-30])
def test_the_null_threshold_is_its_formula_in_float64_for_a_rate_below_float32s_resolution(alpha):
    """Issue 46: with alpha = 1e-6 over T = 100 timesteps, 1 - alpha/T is 1 in float32, so the
    threshold was infinite and memory=test never found a timestep relevant. The threshold is the
    Wilson-Hilferty quantile of the Satterthwaite-matched chi-square, here evaluated in float64
    (the null's moments and the normal's upper alpha/T quantile from SciPy): float32's moments of
    1600 values (relative error a few 1e-7 each, the sums' growth with it) bound the difference
    far below the 1e-4 allowed."""
    from scipy import stats

    from mjx_mips import weighting

    rng = np.random.default_rng(7)
    null = rng.gamma(4.0, 0.01, size=(16, 100))
    q = float(weighting.null_threshold(jnp.asarray(null, jnp.float32), alpha))
    x = np.asarray(jnp.asarray(null, jnp.float32), np.float64)
    m0, v0 = x.mean(), x.var()
    h = 2 * m0**2 / v0
    c = 2 / (9 * h)
    z = stats.norm.isf(alpha / x.shape[-1])
    want = v0 / (2 * m0) * h * (1 - c + z * np.sqrt(c)) ** 3
    assert np.isfinite(q) and q == pytest.approx(want, rel=1e-4)
    r = np.asarray(weighting.evidence(jnp.asarray([m0, 2 * want - m0], jnp.float32), jnp.asarray(null, jnp.float32), alpha))
    np.testing.assert_allclose(r, [0, 2], rtol=1e-3)  # twice the critical excess above the null's mean: 2, not 0
