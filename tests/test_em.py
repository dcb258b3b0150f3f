"""MI-weighted EM against float64 NumPy oracles of the printed equations.

Tolerances: the library runs in float32 (unit roundoff 6e-8). Its posterior is a QR least-squares
solve whose error is ~ roundoff * cond of the stacked square-root factor (~1e2 here), about 2e-6
relative in practice; every comparison is at 1e-4 of the largest entry of the quantity (an
rtol robust to entries near 0), float32-vs-float64 and float32-vs-float32 alike.
"""
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mjx_mips import em, mi, oracles, promp as pm, reps, weighting
from mjx_mips.oracles import posterior as posterior_literal


def test_the_vectorised_oracle_is_the_loop_oracle():
    """mjx_mips.oracles (also behind sweeps/bench.py) against its M-step term by term (oracles.em_step_loops)."""
    p, params, Y, delta = _problem(3)
    for estep in ("trajectory", "weighted"):
        for got, want in zip(oracles.em_step(*params, Y, delta, estep), oracles.em_step_loops(*params, Y, delta, estep)):
            np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)


def _close(got, want, frac=1e-4):
    np.testing.assert_allclose(np.asarray(got, np.float64), want, atol=frac * np.abs(want).max())


# --------------------------------------------------------------------------- problems


def _random_spd(rng, n, scale):
    A = rng.normal(size=(n, n))
    return scale * (A @ A.T / n + 0.2 * np.eye(n))


def _problem(seed, K=12, T=25, F=5, D=2):
    """A ProMP with a dense prior and correlated noise, and data drawn from another ProMP."""
    rng = np.random.default_rng(seed)
    M = D * F
    p = pm.make_promp(T, F, D, duration=1.0)
    mu = rng.normal(size=M)
    Sw = _random_spd(rng, M, 1.0)
    Sy = _random_spd(rng, D, 0.01)
    p = p._replace(
        mu_w=jnp.asarray(mu, jnp.float32), Sigma_w=jnp.asarray(Sw, jnp.float32), Sigma_y=jnp.asarray(Sy, jnp.float32)
    )
    phi = np.asarray(p.phi, np.float64)
    W = mu + 1.5 * rng.normal(size=(K, M))
    Y = np.einsum("kdf,tf->ktd", W.reshape(K, D, F), phi) + 0.1 * rng.normal(size=(K, T, D))
    delta = rng.uniform(0.1, 2.0, size=(K, T))
    return p, (mu, Sw, Sy, phi), Y, delta


def _viapoint_data(seed=0, K=300, T=40, via=12):
    """Fig. 1-like data: high variance at a via-point and at the end; the reward depends on the via-point only."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 1, T)
    bump_via = np.exp(-0.5 * ((t - t[via]) / 0.08) ** 2)
    bump_end = np.exp(-0.5 * ((t - 1.0) / 0.12) ** 2)
    a, b = rng.normal(size=K), rng.normal(size=K)
    Y = np.sin(np.pi * t)[None] + a[:, None] * bump_via + b[:, None] * bump_end
    Y = (Y + 0.02 * rng.normal(size=(K, T)))[..., None]  # D = 1
    R = -np.abs(Y[:, via, 0] - 0.5)
    return Y, R


# --------------------------------------------------------------------------- E-step


@pytest.mark.parametrize("weighted", [False, True])
def test_posterior_information_form_equals_literal_inverse(weighted):
    p, (mu, Sw, Sy, phi), Y, delta = _problem(0)
    c = delta / delta.mean(1, keepdims=True) if weighted else np.ones_like(delta)
    mu_k, Sigma_k = em.posterior(p, jnp.asarray(Y), jnp.asarray(c))
    want_mu, want_S = posterior_literal(mu, Sw, Sy, phi, Y, c)
    _close(mu_k, want_mu)
    _close(Sigma_k, want_S)
    if not weighted:  # c = None is the shared-covariance path of the same E-step
        mu_0, S_0 = em.posterior(p, jnp.asarray(Y), None)
        _close(mu_0, want_mu)
        _close(S_0, want_S)


# --------------------------------------------------------------------------- M-step


@pytest.mark.parametrize("estep", ["trajectory", "weighted"])
def test_em_step_equals_loop_evaluation_of_eqs_5_to_7(estep):
    p, params, Y, delta = _problem(1)
    want_mu, want_Sw, want_Sy = oracles.em_step_loops(*params, Y, delta, estep)
    out = em.em_step(p, jnp.asarray(Y), jnp.asarray(delta), estep)
    _close(out.mu_w, want_mu)
    _close(out.Sigma_w, want_Sw)
    _close(out.Sigma_y, want_Sy)
    np.testing.assert_array_equal(np.asarray(out.phi), np.asarray(p.phi))


def test_weighted_with_constant_rows_reduces_to_trajectory():
    p, _, Y, delta = _problem(2)
    const = np.repeat(delta[:, :1], delta.shape[1], axis=1)  # each trajectory constant over t
    a = em.em_step(p, jnp.asarray(Y), jnp.asarray(const), "trajectory")
    b = em.em_step(p, jnp.asarray(Y), jnp.asarray(const), "weighted")
    for x, y in zip(a, b):
        _close(y, np.asarray(x, np.float64), 1e-4)


def test_zero_weights_return_input_unchanged():
    p, params, Y, delta = _problem(3)
    for estep in ("trajectory", "weighted"):
        out = em.em_step(p, jnp.asarray(Y), jnp.zeros_like(jnp.asarray(delta)), estep)
        for x, y in zip(out, p):
            np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    # A zero row is a trajectory that does not count: same as dropping it, even if its data are
    # NaN (a diverged rollout).
    delta0 = delta.copy()
    delta0[:4] = 0
    Y0 = Y.copy()
    Y0[:4] = np.nan
    for estep in ("trajectory", "weighted"):
        out = em.em_step(p, jnp.asarray(Y0), jnp.asarray(delta0), estep)
        for got, want in zip(out, oracles.em_step_loops(*params, Y[4:], delta[4:], estep)):
            _close(got, want)
    # In the weighted E-step an observation of zero weight has zero precision: its value is unused.
    delta1 = delta.copy()
    delta1[5, 3:9] = 0
    Y1 = Y.copy()
    Y1[5, 3:9] = np.inf
    a = em.em_step(p, jnp.asarray(Y1), jnp.asarray(delta1), "weighted")
    b = em.em_step(p, jnp.asarray(Y), jnp.asarray(delta1), "weighted")
    for x, y in zip(a, b):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_posterior_survives_extreme_precision_ratio():
    # Noise variance 1e-12 of the prior's, and most timesteps unobserved (c = 0): forming the
    # precision I + L^T H L in float32 loses the identity and its Cholesky breaks down (NaN);
    # the QR square-root form of em.py must stay finite and still interpolate the data.
    rng = np.random.default_rng(6)
    K, T, F, D = 12, 25, 5, 2  # the shapes of _problem: no extra compile
    p = pm.make_promp(T, F, D, duration=1.0, weight_std=10.0, obs_std=1e-5)
    Y = rng.normal(size=(K, T, D))
    c = np.zeros((K, T))
    c[:, [2, 11, 20]] = T / 3  # three observed timesteps per trajectory
    mu_k, Sigma_k = em.posterior(p, jnp.asarray(Y), jnp.asarray(c))
    assert np.all(np.isfinite(np.asarray(mu_k))) and np.all(np.isfinite(np.asarray(Sigma_k)))
    S = np.asarray(Sigma_k, np.float64)
    assert np.linalg.eigvalsh(0.5 * (S + S.swapaxes(1, 2))).min() > -1e-6 * np.abs(S).max()
    # Near-noiseless observations are interpolated.
    fit = np.asarray(pm.trajectories(mu_k, p.phi))
    np.testing.assert_allclose(fit[:, [2, 11, 20]], Y[:, [2, 11, 20]], atol=1e-4)
    out = em.em_step(p, jnp.asarray(Y), jnp.asarray(c), "weighted")
    for leaf in out:
        assert np.all(np.isfinite(np.asarray(leaf)))


def test_invalid_estep_raises():
    p, _, Y, delta = _problem(4)
    with pytest.raises(ValueError, match=r"estep='full'.*trajectory.*weighted"):
        em.em_step(p, jnp.asarray(Y), jnp.asarray(delta), estep="full")
    with pytest.raises(ValueError, match=r"estep='full'"):
        em.em_fit(p, jnp.asarray(Y), jnp.asarray(delta), 2, estep="full")


# --------------------------------------------------------------------------- MI weights (eq 1)


def test_eta_and_mi_weights_equal_oracle():
    rng = np.random.default_rng(5)
    K, T, D, B = 200, 6, 2, 5
    R = rng.normal(size=K)
    spread = np.linspace(0.5, 2, T)[None, :, None]  # variance varies over time, and so does MI
    Y = rng.normal(size=(K, T, D)) * spread + np.arange(T)[None, :, None] * R[:, None, None]
    mask = rng.random(K) < 0.85
    Y_bad = np.where(mask[:, None, None], Y, np.nan)
    d = rng.random(K)
    mi_t = mi.timestep_mi(jnp.asarray(Y_bad), jnp.asarray(R), B, mask=jnp.asarray(mask))
    eta_t = weighting.eta(jnp.asarray(Y_bad), mi_t, jnp.asarray(mask))
    want_mi = np.array([sum(oracles.mutual_information(Y[mask, t, j], R[mask], B) for j in range(D)) for t in range(T)])
    want_eta = np.array([np.trace(np.cov(Y[mask, t].T, bias=True)) for t in range(T)]) * want_mi
    np.testing.assert_allclose(np.asarray(mi_t), want_mi, atol=2e-5)
    np.testing.assert_allclose(np.asarray(eta_t), want_eta, rtol=1e-4, atol=1e-5)
    delta = np.asarray(weighting.mi_weights(jnp.asarray(Y_bad), jnp.asarray(R), jnp.asarray(d), B, mask=jnp.asarray(mask)))
    np.testing.assert_allclose(delta, np.where(mask, d, 0)[:, None] * want_eta[None], rtol=1e-4, atol=1e-6)


# --------------------------------------------------------------------------- the algebra of docs/method.md


@functools.cache
def _viapoint_setup():
    """ProMP fitted to the via-point data, REPS weights d, MI weights delta, and the MI profile."""
    Y, R = _viapoint_data()
    T = Y.shape[1]

    @jax.jit
    def setup(Y, R):
        p = pm.fit(Y, pm.basis(T, 10), pm.basis_derivative(T, 10, 1.0))
        d, _ = reps.reps_weights(R, 1.0)
        mi_t = mi.timestep_mi(Y, R, 10)
        return p, d, weighting.mi_weights(Y, R, d, 10), mi_t

    p, d, delta, mi_t = setup(jnp.asarray(Y), jnp.asarray(R))
    return p, jnp.asarray(Y), d, delta, np.asarray(mi_t)


def test_trajectory_variant_equals_reference_in_mu_and_Sigma_w():
    p, Y, d, delta, mi_t = _viapoint_setup()
    T = Y.shape[1]
    # MI varies over time on this data: ~log(10) near the via-point, the plug-in floor
    # (B-1)^2 / (2K) ~ 0.14 elsewhere.
    assert mi_t.max() > 5 * np.median(mi_t)
    mi_em = em.em_step(p, Y, delta, "trajectory")
    ref = em.em_step(p, Y, weighting.reward_weighted_delta(d, T), "trajectory")
    _close(mi_em.mu_w, np.asarray(ref.mu_w, np.float64), 1e-4)
    _close(mi_em.Sigma_w, np.asarray(ref.Sigma_w, np.float64))
    # Only Sigma_y (eq 7) sees eta_t: here it moves by ~5%, 50x the agreement above.
    rel = np.abs(np.asarray(mi_em.Sigma_y) - np.asarray(ref.Sigma_y)).max() / np.abs(np.asarray(ref.Sigma_y)).max()
    assert rel > 0.02


def test_weighted_variant_changes_mu_and_Sigma_w():
    p, Y, d, delta, _ = _viapoint_setup()
    traj = em.em_step(p, Y, delta, "trajectory")
    wtd = em.em_step(p, Y, delta, "weighted")
    rel_S = np.abs(np.asarray(wtd.Sigma_w - traj.Sigma_w)).max() / np.abs(np.asarray(traj.Sigma_w)).max()
    rel_mu = np.abs(np.asarray(wtd.mu_w - traj.mu_w)).max() / np.abs(np.asarray(traj.mu_w)).max()
    assert rel_S > 0.05
    assert rel_mu > 1e-3


def test_reference_method_is_one_line():
    p, Y, d, _, _ = _viapoint_setup()
    T = Y.shape[1]
    fit = em.em_fit(p, Y, weighting.reward_weighted_delta(d, T), 3)
    q = p
    for _ in range(3):
        q = em.em_step(q, Y, jnp.broadcast_to(d[:, None], (Y.shape[0], T)), "trajectory")
    for x, y in zip(fit, q):
        _close(x, np.asarray(y, np.float64), 1e-4)


# --------------------------------------------------------------------------- robustness, jit, vmap


@settings(max_examples=15, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    y_scale=st.sampled_from([1e-3, 1.0, 1e3]),
    sparse=st.floats(0.0, 0.9),
    estep=st.sampled_from(["trajectory", "weighted"]),
)
def test_outputs_are_spd_and_finite(seed, y_scale, sparse, estep):
    rng = np.random.default_rng(seed)
    K, T, D, F = 8, 12, 2, 4
    p = pm.make_promp(T, F, D, duration=1.0, weight_std=rng.uniform(0.01, 10.0))
    Y = y_scale * rng.normal(size=(K, T, D))
    delta = rng.exponential(size=(K, T)) * (rng.random((K, T)) > sparse)
    out = em.em_fit(p, jnp.asarray(Y, jnp.float32), jnp.asarray(delta, jnp.float32), 3, estep)
    for leaf in out:
        assert np.all(np.isfinite(np.asarray(leaf)))
    for S in (out.Sigma_w, out.Sigma_y):
        S = np.asarray(S, np.float64)
        np.testing.assert_array_equal(S, S.T)
        assert np.linalg.eigvalsh(S).min() > 0
        np.linalg.cholesky(np.asarray(S, np.float32))


@pytest.mark.parametrize("estep", ["trajectory", "weighted"])
def test_vmap_over_problems(estep):
    problems = [_problem(10 + i) for i in range(3)]
    P = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *[pr[0] for pr in problems])
    Y = jnp.asarray(np.stack([pr[2] for pr in problems]))
    delta = jnp.asarray(np.stack([pr[3] for pr in problems]))
    batched = jax.jit(jax.vmap(lambda p, y, dl: em.em_step(p, y, dl, estep)))(P, Y, delta)
    for i, (p, _, y, dl) in enumerate(problems):
        single = em.em_step(p, jnp.asarray(y), jnp.asarray(dl), estep)
        for x, s in zip(batched, single):
            _close(x[i], np.asarray(s, np.float64), 1e-4)
