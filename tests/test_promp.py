"""ProMP basics against float64 NumPy oracles.

Tolerances: the library runs in float32 (unit roundoff 6e-8). Direct evaluations are compared at
rtol ~1e-5; solves at ~1e-4 of the largest entry, ~cond * 6e-8 (least squares through the normal
equations, cond(phi^T phi) ~ 1.4e3, at 1e-3); finite differences at the truncation/roundoff level
noted at the test.
"""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_mips import oracles, promp as pm

# Jitted wrappers: promp.py's functions are plain, and eager dispatch compiles op by op.
fit = jax.jit(pm.fit)
condition = jax.jit(pm.condition)
least_squares_weights = jax.jit(pm.least_squares_weights)
trajectory_covariance = jax.jit(pm.trajectory_covariance, static_argnames="include_noise")
sample_weights = jax.jit(pm.sample_weights, static_argnums=2)


def _random_spd(rng, n, scale=1.0):
    A = rng.normal(size=(n, n))
    return scale * (A @ A.T / n + 0.1 * np.eye(n))


@pytest.mark.parametrize("T,F,width", [(50, 5, None), (101, 8, 0.05), (7, 1, None), (30, 12, 0.3)])
def test_basis_rows_sum_to_one(T, F, width):
    phi = np.asarray(pm.basis(T, F, width), np.float64)
    assert phi.shape == (T, F)
    assert np.all(phi >= 0)
    np.testing.assert_allclose(phi.sum(axis=1), 1.0, atol=1e-6)


@pytest.mark.parametrize("F,width,duration", [(5, None, 2.0), (10, 0.05, 0.5)])
def test_dphi_is_time_derivative_of_phi(F, width, duration):
    # Central differences on a fine grid: truncation ~ dt^2 * phi''' and float32 roundoff
    # ~ 6e-8 / dt, both < 1e-3 of max|dphi| here.
    T = 4001
    phi = np.asarray(pm.basis(T, F, width), np.float64)
    dphi = np.asarray(pm.basis_derivative(T, F, duration, width), np.float64)
    dt = duration / (T - 1)
    fd = (phi[2:] - phi[:-2]) / (2 * dt)
    np.testing.assert_allclose(dphi[1:-1], fd, atol=2e-3 * np.abs(dphi).max())


def test_trajectories_are_psi_t_transpose_w():
    rng = np.random.default_rng(0)
    T, F, D = 20, 4, 3
    phi = np.asarray(pm.basis(T, F), np.float64)
    W = rng.normal(size=(5, D * F))
    Y = np.asarray(pm.trajectories(jnp.asarray(W), jnp.asarray(phi)))
    want = np.stack([[oracles.psi_t(phi[t], D) @ w for t in range(T)] for w in W])
    np.testing.assert_allclose(Y, want, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(np.asarray(pm.psi_t(jnp.asarray(phi[3]), D)), oracles.psi_t(phi[3], D), atol=1e-7)


def test_least_squares_equals_lstsq():
    rng = np.random.default_rng(1)
    T, F, D, K = 60, 6, 2, 4
    phi = np.asarray(pm.basis(T, F), np.float64)
    Y = rng.normal(size=(K, T, D))
    W = np.asarray(least_squares_weights(jnp.asarray(Y), jnp.asarray(phi), reg=0.0), np.float64)
    # The design matrix of the whole trajectory, Psi^T [T*D, M], rows in (t, d) order.
    A = np.concatenate([oracles.psi_t(phi[t], D) for t in range(T)])
    want = np.stack([np.linalg.lstsq(A, Y[k].reshape(-1), rcond=None)[0] for k in range(K)])
    assert np.linalg.cond(phi.T @ phi) < 1e4  # so float32 normal equations lose < 1e-3
    np.testing.assert_allclose(W, want, rtol=1e-3, atol=1e-3 * np.abs(want).max())


def test_condition_equals_information_form():
    rng = np.random.default_rng(2)
    T, F, D = 30, 5, 2
    M = D * F
    p = pm.make_promp(T, F, D, duration=1.0)
    mu = rng.normal(size=M)
    Sw = _random_spd(rng, M)
    p = p._replace(mu_w=jnp.asarray(mu, jnp.float32), Sigma_w=jnp.asarray(Sw, jnp.float32))
    t, y, So = 11, rng.normal(size=D), _random_spd(rng, D, 0.01)
    out = condition(p, t, jnp.asarray(y, jnp.float32), jnp.asarray(So, jnp.float32))
    # Textbook Bayes in information form, an algebra independent of the gain form in promp.py.
    P = oracles.psi_t(np.asarray(p.phi, np.float64)[t], D)
    prec = np.linalg.inv(Sw) + P.T @ np.linalg.solve(So, P)
    S_new = np.linalg.inv(prec)
    mu_new = S_new @ (np.linalg.solve(Sw, mu) + P.T @ np.linalg.solve(So, y))
    np.testing.assert_allclose(np.asarray(out.mu_w), mu_new, atol=1e-4 * np.abs(mu_new).max())
    np.testing.assert_allclose(np.asarray(out.Sigma_w), S_new, atol=1e-4 * np.abs(Sw).max())


def test_trajectory_covariance_equals_loops():
    rng = np.random.default_rng(3)
    T, F, D = 15, 4, 3
    M = D * F
    p = pm.make_promp(T, F, D, duration=1.5)
    Sw = _random_spd(rng, M)
    Sy = _random_spd(rng, D, 0.01)
    p = p._replace(Sigma_w=jnp.asarray(Sw, jnp.float32), Sigma_y=jnp.asarray(Sy, jnp.float32))
    pos, vel = trajectory_covariance(p)
    pos0, _ = trajectory_covariance(p, include_noise=False)
    phi, dphi = np.asarray(p.phi, np.float64), np.asarray(p.dphi, np.float64)
    want_pos = np.stack([oracles.psi_t(phi[t], D) @ Sw @ oracles.psi_t(phi[t], D).T for t in range(T)])
    want_vel = np.stack([oracles.psi_t(dphi[t], D) @ Sw @ oracles.psi_t(dphi[t], D).T for t in range(T)])
    np.testing.assert_allclose(np.asarray(pos0), want_pos, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(np.asarray(pos), want_pos + Sy, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(np.asarray(vel), want_vel, rtol=1e-5, atol=1e-5 * np.abs(want_vel).max())


def test_fit_recovers_sample_moments_and_samples_have_the_moments():
    rng = np.random.default_rng(4)
    T, F, D, K = 40, 5, 2, 3000
    p = pm.make_promp(T, F, D, duration=1.0, mu_w=rng.normal(size=D * F), weight_std=0.5)
    W = sample_weights(p, jax.random.PRNGKey(0), K)
    Y = pm.trajectories(W, p.phi)
    fitted = fit(Y, p.phi, p.dphi, reg=0.0)
    W64 = np.asarray(W, np.float64)
    np.testing.assert_allclose(np.asarray(fitted.mu_w), W64.mean(0), atol=2e-3)
    np.testing.assert_allclose(np.asarray(fitted.Sigma_w), np.cov(W64.T, bias=True), atol=2e-3)
    # Monte Carlo: 3000 samples give the moments to ~3 / sqrt(K) of the std.
    np.testing.assert_allclose(W64.mean(0), np.asarray(p.mu_w), atol=0.05)
    np.testing.assert_allclose(np.cov(W64.T), np.asarray(p.Sigma_w), atol=0.03)


def test_blend_per_timestep_matches_the_trajectory_space_oracle():
    rng = np.random.default_rng(5)
    T, F, D = 30, 6, 2
    M = D * F
    old = pm.make_promp(T, F, D, 1.0)._replace(mu_w=jnp.asarray(rng.normal(size=M), jnp.float32),
                                              Sigma_w=jnp.asarray(_random_spd(rng, M), jnp.float32))
    new = old._replace(mu_w=jnp.asarray(rng.normal(size=M), jnp.float32),
                       Sigma_w=jnp.asarray(_random_spd(rng, M, 0.3), jnp.float32),
                       Sigma_y=jnp.asarray(_random_spd(rng, D, 0.01), jnp.float32))
    phi = np.asarray(old.phi, np.float64)
    args = [np.asarray(x, np.float64) for x in (old.mu_w, old.Sigma_w, new.mu_w, new.Sigma_w)]
    blend = jax.jit(pm.blend_per_timestep)
    for e in (rng.uniform(size=T), np.zeros(T), np.ones(T), (np.arange(T) > T // 2).astype(float)):
        got = blend(old, new, jnp.asarray(e, jnp.float32))
        want_mu, want_S = oracles.blend(*args, phi, D, e)
        # pinv of the basis (cond ~1e2 here) and products of M x M matrices in float32
        np.testing.assert_allclose(np.asarray(got.mu_w), want_mu, atol=1e-4 * np.abs(want_mu).max())
        np.testing.assert_allclose(np.asarray(got.Sigma_w), want_S, atol=1e-4 * np.abs(want_S).max())
        np.testing.assert_array_equal(np.asarray(got.Sigma_y), np.asarray(new.Sigma_y))
    # the ends of the blend are the two ProMPs themselves
    np.testing.assert_allclose(np.asarray(blend(old, new, jnp.zeros(T)).mu_w), args[0], atol=1e-4 * np.abs(args[0]).max())
    np.testing.assert_allclose(np.asarray(blend(old, new, jnp.ones(T)).Sigma_w), args[3], atol=1e-4 * np.abs(args[3]).max())


def test_condition_refuses_a_timestep_past_the_horizon():
    p = pm.make_promp(11, 4, 2, 1.0)
    y, S = jnp.zeros(2), 1e-4 * jnp.eye(2)
    with pytest.raises(ValueError, match=r"t_index=11: must be in \[0, 11\)"):
        pm.condition(p, 11, y, S)
    with pytest.raises(ValueError, match=r"t_index=-1"):
        pm.condition(p, -1, y, S)
    with pytest.raises(Exception, match=r"t_index=150: must be in \[0, 11\)"):  # traced: raised when it runs
        jax.block_until_ready(condition(p, jnp.asarray(150), y, S))
    jax.block_until_ready(condition(p, jnp.asarray(10), y, S))  # the last timestep is fine
