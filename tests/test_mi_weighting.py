"""The methods that keep exploration where the reward does not look (mi_em_mix, mi_em_cond): their
updates against float64 NumPy oracles, their exact ends (nothing relevant: the current
distribution; everything relevant: reward_em's update of the same batch, bitwise), and the
remembered relevance.

Tolerances. mix_per_weight is elementwise: each entry is two products and a sum of float32
numbers, within 4 eps32 of the float64 value relative to the larger input entry. keep_conditional
rotates (an SVD of the masked basis), solves with S_aa (condition number < 50 for the matrices
below) and multiplies M x M matrices: float32 rounding of about M * cond * eps32 = 12 * 50 * 1.2e-7
= 7e-5 of the largest entry, so 2e-4 of it is asserted.
"""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_mips import promp as pm
from mjx_mips import oracles, weighting
from mjx_mips.methods import make_method
from mjx_mips.methods.base import Batch
from mjx_mips.validation import ConfigError

EPS32 = float(np.finfo(np.float32).eps)


def _random_spd(rng, n, scale=1.0):
    A = rng.normal(size=(n, n))
    return scale * (A @ A.T / n + 0.1 * np.eye(n))


def _pair(seed=0, T=30, F=6, D=2):
    """Two ProMPs on one basis (old, new) with random means and SPD covariances."""
    rng = np.random.default_rng(seed)
    M = D * F
    old = pm.make_promp(T, F, D, 1.0)._replace(mu_w=jnp.asarray(rng.normal(size=M), jnp.float32),
                                              Sigma_w=jnp.asarray(_random_spd(rng, M), jnp.float32))
    new = old._replace(mu_w=jnp.asarray(rng.normal(size=M), jnp.float32),
                       Sigma_w=jnp.asarray(_random_spd(rng, M, 0.3), jnp.float32),
                       Sigma_y=jnp.asarray(_random_spd(rng, D, 0.01), jnp.float32))
    return old, new


def _f64(*xs):
    return [np.asarray(x, np.float64) for x in xs]


def _same(a: pm.ProMP, b: pm.ProMP) -> None:
    for x, y in zip(a, b):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


# --------------------------------------------------------------------------- mix_per_weight
def test_mix_per_weight_gives_the_convex_means_and_variances_of_the_oracle():
    old, new = _pair()
    mo, So, mn, Sn = _f64(old.mu_w, old.Sigma_w, new.mu_w, new.Sigma_w)
    e = np.random.default_rng(1).uniform(size=mo.size)
    got = jax.jit(pm.mix_per_weight)(old, new, jnp.asarray(e, jnp.float32))
    e = np.asarray(jnp.asarray(e, jnp.float32), np.float64)  # the float32 e the function saw
    a, b = np.sqrt(e), np.sqrt(1 - e)
    want_S = np.outer(a, a) * Sn + np.outer(b, b) * So
    np.testing.assert_allclose(np.asarray(got.mu_w), e * mn + (1 - e) * mo, rtol=0,
                               atol=4 * EPS32 * np.maximum(np.abs(mn), np.abs(mo)).max())
    np.testing.assert_allclose(np.asarray(got.Sigma_w), want_S, rtol=0, atol=8 * EPS32 * (np.abs(Sn) + np.abs(So)).max())
    # the variances are the convex combinations, and the result is PSD without any projection
    np.testing.assert_allclose(np.diag(want_S), e * np.diag(Sn) + (1 - e) * np.diag(So), rtol=1e-12)
    assert np.linalg.eigvalsh(np.asarray(got.Sigma_w, np.float64)).min() > 0


def test_mix_per_weight_ends_are_the_two_distributions_bitwise():
    old, new = _pair()
    M = old.mu_w.shape[0]
    mix = jax.jit(pm.mix_per_weight)
    _same(mix(old, new, jnp.zeros(M)), old)
    _same(mix(old, new, jnp.ones(M)), new)


def test_a_block_with_zero_relevance_keeps_its_marginal_exactly():
    old, new = _pair()
    e = np.zeros(old.mu_w.shape[0], np.float32)
    e[:6] = 1.0  # the first joint follows new, the second keeps old's
    got = pm.mix_per_weight(old, new, jnp.asarray(e))
    np.testing.assert_array_equal(np.asarray(got.mu_w)[6:], np.asarray(old.mu_w)[6:])
    np.testing.assert_array_equal(np.asarray(got.Sigma_w)[6:, 6:], np.asarray(old.Sigma_w)[6:, 6:])
    np.testing.assert_array_equal(np.asarray(got.Sigma_w)[:6, 6:], 0.0)  # drawn independently


# --------------------------------------------------------------------------- keep_conditional
@pytest.mark.parametrize("lo, hi", [(10, 16), (0, 4), (24, 30)])
@pytest.mark.parametrize("shrunk", [False, True])
def test_keep_conditional_is_jeffreys_rule_of_the_oracle(lo, hi, shrunk):
    """shrunk: new = a shrunk copy of old (0.3 old + a random PSD of norm 0.01: no relevant direction
    is widened, so the gain bound never binds and the rule is the textbook one); else a random new,
    which widens some relevant directions, where the oracle bounds the gain as the docstring says."""
    old, new = _pair()
    if shrunk:
        rng = np.random.default_rng(2)
        new = new._replace(Sigma_w=jnp.asarray(0.3 * np.asarray(old.Sigma_w, np.float64) + _random_spd(rng, old.mu_w.size, 0.003),
                                               jnp.float32))
    T, D = old.n_steps, old.n_dims
    relevant = np.zeros(T, bool)
    relevant[lo:hi] = True
    got, info = jax.jit(pm.keep_conditional, static_argnums=3)(old, new, jnp.asarray(relevant), 0.01)
    mo, So, mn, Sn, phi = _f64(old.mu_w, old.Sigma_w, new.mu_w, new.Sigma_w, old.phi)
    mu, S, keep = oracles.jeffrey(mo, So, mn, Sn, phi, D, relevant, 0.01)
    assert 0 < keep.sum() < keep.size  # a real split
    np.testing.assert_allclose(np.asarray(got.mu_w), mu, rtol=0, atol=2e-4 * np.abs(mu).max())
    np.testing.assert_allclose(np.asarray(got.Sigma_w), S, rtol=0, atol=2e-4 * np.abs(S).max())
    np.testing.assert_array_equal(np.asarray(got.Sigma_y), np.asarray(new.Sigma_y))
    assert float(info.fallback) == 0 and float(info.correlation) < 1
    if shrunk:  # nothing bound: the unbounded oracle is the same rule
        assert float(info.widened) == 0
        mu0, S0, _ = oracles.jeffrey(mo, So, mn, Sn, phi, D, relevant, 0.01, bounded=False)
        np.testing.assert_allclose(mu, mu0, rtol=0, atol=1e-12 * np.abs(mu).max())
        np.testing.assert_allclose(S, S0, rtol=0, atol=1e-12 * np.abs(S).max())
    # the oracle's own promise: at the relevant timesteps the trajectory distribution is new's, up to
    # the directions left out (each moves them by < tol * s_1 per unit of its coordinate)
    P = np.kron(np.eye(D), phi[relevant])
    s1 = np.linalg.svd(phi[relevant], compute_uv=False)[0]
    spread = np.sqrt(np.abs(np.diag(So)).max() + np.abs(np.diag(Sn)).max())
    assert np.abs(P @ mu - P @ mn).max() <= 0.01 * s1 * np.sqrt(mo.size) * (np.abs(mo).max() + np.abs(mn).max())
    assert np.abs(P @ S @ P.T - P @ Sn @ P.T).max() <= 2 * 0.01 * s1 * np.sqrt(mo.size) * spread**2 + 1e-12
    # and the bound's: the rest's covariance (rotated, b-block) is at most old's
    _, _, Vt = np.linalg.svd(np.where(relevant[:, None], phi, 0.0))
    U = np.kron(np.eye(D), Vt.T)
    b = np.flatnonzero(~np.tile(keep, D))
    excess = (U.T @ So @ U - U.T @ S @ U)[np.ix_(b, b)]
    assert np.linalg.eigvalsh(excess).min() >= -1e-10


def test_keep_conditional_ends_are_the_two_distributions_bitwise_and_a_self_update_keeps_it():
    old, new = _pair()
    T = old.n_steps
    cond = lambda *a: jax.jit(pm.keep_conditional, static_argnums=3)(*a)[0]  # noqa: E731
    _same(cond(old, new, jnp.zeros(T, bool), 0.01), old)
    _same(cond(old, new, jnp.ones(T, bool), 1e-9), new)  # every direction relevant
    same = cond(old, old, jnp.asarray(np.arange(T) < 12), 0.01)
    np.testing.assert_allclose(np.asarray(same.mu_w), np.asarray(old.mu_w), atol=2e-4 * np.abs(np.asarray(old.mu_w)).max())
    np.testing.assert_allclose(np.asarray(same.Sigma_w), np.asarray(old.Sigma_w), atol=2e-4 * np.abs(np.asarray(old.Sigma_w)).max())


# --------------------------------------------------------------------------- relevance
def test_weight_relevance_mean_and_max_by_hand():
    phi = np.asarray(pm.basis(20, 4), np.float64)
    e = np.linspace(0.0, 1.0, 20) ** 2
    mean = np.asarray(weighting.weight_relevance(jnp.asarray(e, jnp.float32), jnp.asarray(phi, jnp.float32), 2, "mean"))
    np.testing.assert_allclose(mean, np.tile(phi.T @ e / phi.sum(0), 2), rtol=1e-5)
    top = np.asarray(weighting.weight_relevance(jnp.asarray(e, jnp.float32), jnp.asarray(phi, jnp.float32), 2, "max"))
    want = [e[phi[:, f] >= weighting.SUPPORT * phi[:, f].max()].max() for f in range(4)]
    np.testing.assert_allclose(top, np.tile(want, 2), rtol=1e-6)
    with pytest.raises(ValueError, match="how='median'"):
        weighting.weight_relevance(jnp.asarray(e), jnp.asarray(phi), 2, "median")


def _batch(mi_t, floor=0.1, T=None):
    mi_t = jnp.asarray(mi_t, jnp.float32)
    T = mi_t.shape[0]
    z = jnp.zeros((4, T, 1))
    return Batch(jnp.zeros((4, 2)), z, z[..., 0], jnp.zeros(4), jnp.ones(4, bool), mi_t, floor)


def test_remembered_relevance_is_the_running_maximum_of_the_debiased_score():
    from mjx_mips.methods._relevance import RememberedParams, remembered_relevance

    params = RememberedParams()
    memory = jnp.zeros(4)
    profiles = [[0.5, 0.1, 0.1, 0.1], [0.15, 0.1, 0.3, 0.1], [0.1, 0.1, 0.1, 0.7]]
    top = np.zeros(4)
    for mi in profiles:
        memory, e = remembered_relevance(params, memory, _batch(mi))
        top = np.maximum(top, np.maximum(np.asarray(mi) - 0.1, 0))
        np.testing.assert_allclose(np.asarray(memory), top, rtol=1e-6)
        np.testing.assert_allclose(np.asarray(e), top / top.max(), rtol=1e-6)
    # the first timestep, learned in the first batch, keeps its relevance; memory=none forgets it
    assert float(e[0]) == pytest.approx(0.4 / 0.6, rel=1e-6)
    _, e_now = remembered_relevance(RememberedParams(memory="none"), memory, _batch(profiles[-1]))
    assert float(e_now[0]) == 0.0


def test_tested_relevance_rises_at_once_and_halves_every_half_life():
    """memory=test by hand: r_t = the excess over the null's mean in units of the critical excess;
    the memory is the running maximum of r_t halving every half_life batches, e_t = min(memory/2, 1)."""
    from mjx_mips.methods._relevance import RememberedParams, remembered_relevance

    params = RememberedParams(memory="test", alpha=0.05, half_life=2.0)
    rng = np.random.default_rng(0)
    null = jnp.asarray(0.1 + 0.01 * rng.normal(size=(8, 4)), jnp.float32)  # a null of mean ~0.1
    q = float(weighting.null_threshold(null, 0.05))
    m0 = float(jnp.mean(null))
    crit = q - m0
    batch = lambda mi: _batch(mi)._replace(mi_null=null)  # noqa: E731
    memory = jnp.zeros(4)
    # timestep 0 tells strongly (4 critical excesses), 1 just passes, 2 and 3 read the null
    first = [m0 + 4 * crit, m0 + 1.2 * crit, m0, m0 - crit]
    memory, e = remembered_relevance(params, memory, batch(first))
    np.testing.assert_allclose(np.asarray(memory), [4, 1.2, 0, 0], rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(np.asarray(e), [1, 0.6, 0, 0], rtol=1e-4, atol=1e-6)
    quiet = [m0] * 4
    for n in range(1, 5):  # no more telling: the evidence halves every 2 batches
        memory, e = remembered_relevance(params, memory, batch(quiet))
        np.testing.assert_allclose(np.asarray(memory), np.array([4, 1.2, 0, 0]) * 0.5 ** (n / 2), rtol=1e-4, atol=1e-6)
    # after 4 batches the strong one is still relevant (4 / 4 = 1 -> e = 0.5), the weak one is not
    assert float(e[0]) == pytest.approx(0.5, rel=1e-4) and float(e[1]) < 0.5
    # a new target counts in its first batch whatever the others' strength
    memory, e = remembered_relevance(params, memory, batch([m0, m0, m0 + 1.01 * crit, m0]))
    assert float(e[2]) >= 0.5


def test_mi_em_cond_with_the_tested_relevance_needs_and_gets_the_null():
    task, state, batch = _synthetic_batch()
    K, M = batch.W.shape
    assert not make_method("mi_em_cond", K, M).needs_null
    method = make_method("mi_em_cond", K, M, memory="test")
    assert method.needs_null and batch.mi_null is None  # the batch of _synthetic_batch was made for reward_em
    from mjx_mips.mi import MISettings

    with_null = batch._replace(mi_null=MISettings(n_bins=4).null(batch.Y, batch.returns, batch.valid))
    new, info = jax.jit(method.tell)(method.init(task.init_promp())._replace(promp=state.promp, floor_var=state.floor_var),
                                     with_null)
    assert all(np.all(np.isfinite(np.asarray(x))) for x in jax.tree.leaves(new))
    assert {"cond_widened", "cond_correlation", "cond_fallback", "relevant_share"} <= set(info)


# --------------------------------------------------------------------------- the methods
def _synthetic_batch(K=32, seed=0):
    """A batch of the synthetic task (no physics): its rollouts are the desired trajectories."""
    from mjx_mips.mi import MISettings
    from mjx_mips.search import iteration_key, make_search
    from mjx_mips.tasks import get_task

    task = get_task("synthetic")
    search = make_search(task, make_method("reward_em", K, task.n_weights), MISettings(n_bins=4))
    state = search.init()
    sampled = search.rollout_phase(state, iteration_key(jax.random.PRNGKey(seed), 0))
    from mjx_mips.search import batch_of

    return task, state, batch_of(sampled.rollout, sampled.W, "desired", MISettings(n_bins=4))


@pytest.mark.slow  # op by op: 25 s; the fast tier checks both updates' ends bitwise above
def test_the_ends_of_both_methods_are_the_current_distribution_and_reward_ems_update_bitwise():
    task, state, batch = _synthetic_batch()
    K, M = batch.W.shape
    with jax.disable_jit():  # op by op: the same operations give the same bits in both methods
        ref, _ = make_method("reward_em", K, M).tell(state, batch)
        for method, kw in (("mi_em_mix", {"relevance": "constant", "e_const": 1.0}), ("mi_em_cond", {"threshold": 0.0, "tol": 1e-30})):
            m = make_method(method, K, M, **kw)
            new, info = m.tell(m.init(task.init_promp())._replace(promp=state.promp, floor_var=state.floor_var), batch)
            _same(new.promp, ref.promp)
        keep = make_method("mi_em_mix", K, M, relevance="constant", e_const=0.0)
        new, _ = keep.tell(keep.init(task.init_promp())._replace(promp=state.promp, floor_var=state.floor_var), batch)
        _same(new.promp, state.promp)


@pytest.mark.parametrize("per_weight", ["mean", "max"])
def test_mixed_with_itself_the_end_point_keeps_its_std(per_weight):
    """blend_step's measurement: the current distribution mixed with itself (nothing to move
    towards) keeps the end point's std to >= 0.999; mi_em_blend's projection lost 1.6-2.3% here.
    On synthetic's initial ProMP (an ML fit: correlated weights), e_t a via-point bump."""
    from mjx_mips.tasks import get_task

    promp = get_task("synthetic").init_promp()
    t = np.linspace(0, 1, promp.n_steps)
    e_t = np.exp(-0.5 * ((t - 0.5) / 0.08) ** 2)
    e_w = weighting.weight_relevance(jnp.asarray(e_t, jnp.float32), promp.phi, promp.n_dims, per_weight)
    std = lambda p: np.sqrt(np.asarray(pm.trajectory_covariance(p, include_noise=False)[0], np.float64)[:, 0, 0])  # noqa: E731
    kept = std(pm.mix_per_weight(promp, promp, e_w)) / std(promp)
    assert kept[-1] >= 0.999
    assert np.all(kept <= 1 + 1e-6)  # mixing a distribution with itself never adds spread (Cauchy-Schwarz)


def test_settings_are_checked():
    with pytest.raises(ConfigError, match=r"e_const=1.5: must be a number in \[0, 1\]"):
        make_method("mi_em_mix", 8, 10, relevance="constant", e_const=1.5)
    with pytest.raises(ConfigError, match="memory='ema': choose one of max, test, none"):
        make_method("mi_em_cond", 8, 10, memory="ema")
    with pytest.raises(ConfigError, match=r"alpha=1.0: must be a number in \(0, 1\)"):
        make_method("mi_em_cond", 8, 10, memory="test", alpha=1.0)
    with pytest.raises(ConfigError, match=r"alpha=1e-39: must be >= 1.175494e-38 \(float32's smallest normal number"):
        make_method("mi_em_cond", 8, 10, memory="test", alpha=1e-39)
    with pytest.raises(ConfigError, match="half_life=0: must be > 0"):
        make_method("mi_em_mix", 8, 10, memory="test", half_life=0)
    with pytest.raises(ConfigError, match="relevance='eta': memory=test tests the MI itself: use relevance=mi with it"):
        make_method("mi_em_cond", 8, 10, memory="test", relevance="eta")
    with pytest.raises(ConfigError, match="tol=0: must be > 0"):
        make_method("mi_em_cond", 8, 10, tol=0)
