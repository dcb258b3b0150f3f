"""Policy-search methods: the update rules against float64 NumPy oracles, the registry, and a few
iterations of every method on the physics-free task (each must improve the mean trajectory's reward)."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_mips.promp import make_promp
from mjx_mips.methods import Method, apply_floor, get_method, make_method, method_names, register
from mjx_mips.methods.pi2 import pi2_probabilities, pi2_update
from mjx_mips.methods.reward_em import reward_proportional_weights
from mjx_mips.mi import MISettings
from mjx_mips.search import iteration_key, make_search
from mjx_mips.validation import ConfigError
from mjx_mips.tasks import get_task

METHODS = method_names()


def _np_pi2_probabilities(r, valid, h):
    K, T = r.shape
    P = np.zeros((K, T))
    for t in range(T):
        S = np.array([-r[k, t:].sum() for k in range(K)])
        Sv = S[valid]
        e = np.where(valid, np.exp(-h * (S - Sv.min()) / (Sv.max() - Sv.min())), 0.0)
        P[:, t] = e / e.sum()
    return P


def test_pi2_probabilities_match_cost_to_go_oracle():
    rng = np.random.default_rng(0)
    r = rng.normal(size=(12, 7))
    valid = np.ones(12, bool)
    valid[[2, 5]] = False
    r_bad = r.copy()
    r_bad[2] = np.nan  # an invalid sample's rewards never reach the arithmetic
    P = pi2_probabilities(jnp.asarray(np.where(valid[:, None], r_bad, 0.0), jnp.float32), jnp.asarray(valid), 10.0)
    np.testing.assert_allclose(np.asarray(P), _np_pi2_probabilities(r, valid, 10.0), atol=2e-6)
    assert np.all(np.asarray(P)[~valid] == 0)


def test_pi2_update_matches_loop_oracle():
    rng = np.random.default_rng(1)
    T, F, D, K = 9, 4, 2, 10
    promp = make_promp(T, F, D, 1.0, mu_w=rng.normal(size=D * F), weight_std=0.5)
    W = rng.normal(size=(K, D * F)).astype(np.float32)
    P = rng.random((K, T))
    P /= P.sum(0)
    mu, Sigma = pi2_update(promp, jnp.asarray(W), jnp.asarray(P, jnp.float32))
    phi = np.asarray(promp.phi, np.float64)
    mu0 = np.asarray(promp.mu_w, np.float64)
    eps = W.astype(np.float64) - mu0
    dtheta = np.zeros(D * F)
    for d in range(D):
        for f in range(F):
            num = den = 0.0
            for t in range(T):
                step = sum(P[k, t] * eps[k, d * F + f] for k in range(K))
                num += (T - t) * phi[t, f] * step
                den += (T - t) * phi[t, f]
            dtheta[d * F + f] = num / den
    np.testing.assert_allclose(np.asarray(mu), mu0 + dtheta, atol=1e-5)
    spread = W.astype(np.float64) - (mu0 + dtheta)
    cov = sum(P[k, 0] * np.outer(spread[k], spread[k]) for k in range(K))
    np.testing.assert_allclose(np.asarray(Sigma), cov, atol=1e-5)


def test_reward_proportional_weights():
    R = jnp.array([-3.0, -1.0, -2.0, jnp.nan])
    valid = jnp.array([True, True, True, False])
    d = np.asarray(reward_proportional_weights(jnp.where(valid, R, 0.0), valid))
    np.testing.assert_allclose(d, [0.0, 2 / 3, 1 / 3, 0.0], atol=1e-7)
    equal = reward_proportional_weights(jnp.zeros(4), jnp.ones(4, bool))
    np.testing.assert_allclose(np.asarray(equal), 0.25)


def test_apply_floor_raises_only_small_variances():
    S = jnp.array([[4.0, 1e-3], [1e-3, 1e-6]])  # SPD; adding a PSD diagonal keeps it SPD
    out = np.asarray(apply_floor(S, jnp.array([1.0, 0.01])))
    np.testing.assert_allclose(out, [[4.0, 1e-3], [1e-3, 0.01]])
    assert np.all(np.linalg.eigvalsh(out) > 0)


def test_unknown_method_and_variants_are_refused():
    with pytest.raises(ConfigError, match="method='ppo': choose one of mi_em, reward_em, pi2, cmaes"):
        get_method("ppo")
    with pytest.raises(ConfigError, match="estep='x'"):
        get_method("mi_em").Params(estep="x")
    with pytest.raises(TypeError, match="mi_em takes EMParams, got PI2Params"):
        get_method("mi_em")(get_method("pi2").Params(), 16, 20)
    with pytest.raises(ConfigError, match="batch=1: must be an integer >= 2"):
        make_method("pi2", 1, 20)


def test_registry_takes_new_methods_and_refuses_clashes():
    assert METHODS[:4] == ["mi_em", "reward_em", "pi2", "cmaes"]
    with pytest.raises(TypeError):
        register(object)

    class Other(get_method("pi2")):
        pass

    with pytest.raises(ValueError, match="a different method named 'pi2' is registered already"):
        register(Other)
    assert issubclass(get_method("pi2"), Method)


@pytest.mark.parametrize("method", METHODS)
def test_every_method_improves_the_synthetic_task(method):
    task = get_task("synthetic")
    search = make_search(task, make_method(method, 64, task.n_weights), MISettings(n_bins=6))
    step = search.iteration  # the phases as the runner runs them: test_cli's real runs load these programs
    state = search.init()
    key = jax.random.PRNGKey(0)
    first = None
    for i in range(8):
        state, m = step(state, iteration_key(key, i))
        first = m if first is None else first
        assert all(np.isfinite(np.asarray(v)).all() for v in m.values()), m
    assert m["mean_traj_reward"] > first["mean_traj_reward"]
    assert m["mean_reward"] > first["mean_reward"]
    floor = np.asarray(state.floor_var)
    assert np.all(np.diag(np.asarray(state.promp.Sigma_w)) >= floor * (1 - 1e-4))


def test_tempered_weights_and_relevance_match_oracles():
    from mjx_mips.weighting import timestep_relevance
    from mjx_mips.methods.mi_em_tempered import tempered_weights

    rng = np.random.default_rng(3)
    K, T = 9, 6
    d = rng.dirichlet(np.ones(K))
    valid = np.ones(K, bool)
    valid[4] = False
    d[4] = 0.0
    d /= d.sum()
    e = np.array([0.0, 0.25, 0.5, 1.0, 0.75, 0.1])
    got = np.asarray(tempered_weights(jnp.asarray(d, jnp.float32), jnp.asarray(e, jnp.float32), jnp.asarray(valid)))
    want = np.where(valid[:, None], d[:, None] ** e[None, :], 0.0)
    want /= want.sum(0)
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(got[:, 0][valid], 1 / valid.sum(), rtol=1e-6)  # e = 0: uniform
    mi = np.array([0.1, 0.9, 0.3, 0.05, 0.6, 0.2])
    tr = np.array([1.0, 0.5, 2.0, 1.0, 1.0, 3.0])
    for trace, floor in ((None, 0.0), (tr, 0.0), (None, 0.2), (tr, 0.2)):
        s = np.maximum(mi - floor, 0) * (1 if trace is None else trace)
        out = timestep_relevance(jnp.asarray(mi), None if trace is None else jnp.asarray(tr), floor)
        np.testing.assert_allclose(np.asarray(out), s / s.max(), rtol=1e-6)
    assert np.all(np.asarray(timestep_relevance(jnp.asarray(mi), None, 5.0)) == 0)  # nothing above the floor


def test_blend_keeps_uninformative_timesteps_and_moves_informative_ones():
    """mi_em_blend on synthetic: where e_t = 0 the distribution stays, where e_t = 1 it is the reference's."""
    task = get_task("synthetic")
    K = 128
    search = make_search(task, make_method("mi_em_blend", K, task.n_weights), MISettings(n_bins=6))
    state = search.init()
    W, ro, _, _ = search.rollout_phase(state, iteration_key(jax.random.PRNGKey(0), 0))
    new, m = search.update_phase(state, W, ro)
    ref_search = make_search(task, make_method("reward_em", K, task.n_weights), MISettings(n_bins=6))
    ref, _ = ref_search.update_phase(state, W, ro)
    from mjx_mips.promp import trajectory_covariance

    std = lambda p: np.sqrt(np.asarray(trajectory_covariance(p, include_noise=False)[0])[:, 0, 0])  # noqa: E731
    s_new, s_old, s_ref = std(new.promp), std(state.promp), std(ref.promp)
    t_via = task.target_indices[0]
    assert 0.4 <= float(m["relevance_argmax_phase"]) <= 0.6  # the via-point is the informative part
    assert abs(s_new[t_via] - s_ref[t_via]) < 0.2 * s_old[t_via]  # moved to the reference there ...
    assert abs(s_new[-1] - s_old[-1]) < 0.05 * s_old[-1]  # ... and kept at the end, where R says nothing
