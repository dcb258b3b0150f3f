"""method=evosax: each evosax strategy over the ProMP weights (mjx_mips/methods/evosax_es.py).

The wiring is checked against evosax's own strategy driven directly, in the scaled coordinates,
on the same fitness and keys (the means must agree); the mapping of the state to a ProMP against
float64 NumPy formulas written from the strategies' sampling rules, and against the moments of
a large population it then samples; learning on a quadratic and on the synthetic task; the
one-line errors; and seeds as one program."""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from _cli import metrics, run_cli
from _tiers import fast_first
from mjx_mips import backend
from mjx_mips.methods import Batch, get_method, make_method
from mjx_mips.methods.evosax_es import STRATEGIES, from_scaled, scaled_start, to_scaled
from mjx_mips.mi import MISettings
from mjx_mips.promp import make_promp
from mjx_mips.search import iteration_key, make_search
from mjx_mips.tasks import get_task
from mjx_mips.validation import ConfigError

K, F = 32, 5


def _promp(n_dims=4, seed=0):
    """A prior with a nonzero mean and unequal stds, so that the scaling is not the identity."""
    rng = np.random.default_rng(seed)
    M = n_dims * F
    return make_promp(20, F, n_dims, 1.0, mu_w=rng.normal(size=M), weight_std=rng.uniform(0.3, 2.0, size=M))


def _target(M):
    return jnp.asarray(np.random.default_rng(7).normal(size=M), jnp.float32)


def _batch(W, returns):
    k = W.shape[0]
    return Batch(W, jnp.zeros((k, 1, 1)), jnp.zeros((k, 1)), returns, jnp.ones(k, bool), jnp.zeros(1))


def _direct(strategy, K, M):
    """evosax's strategy built as the docstring's table says, in x, with its first state."""
    import optax
    from evosax import algorithms as A
    from evosax.core.optimizer import clipup

    x0, key = jnp.zeros(M), jax.random.PRNGKey(0)
    if strategy == "cma_es":
        es = A.CMA_ES(population_size=K, solution=x0)
        p = es.default_params.replace(std_min=0.01)
    elif strategy == "sep_cma_es":
        es = A.Sep_CMA_ES(population_size=K, solution=x0)
        p = es.default_params.replace(std_min=0.01)
    elif strategy == "open_es":
        es = A.Open_ES(population_size=K, solution=x0, optimizer=optax.adam(0.3), std_schedule=optax.constant_schedule(1.0))
        p = es.default_params
    elif strategy == "pgpe":
        es = A.PGPE(population_size=K, solution=x0, optimizer=clipup(learning_rate=0.1, max_velocity=0.2))
        p = es.default_params
    elif strategy in ("snes", "xnes"):
        es = (A.SNES if strategy == "snes" else A.xNES)(population_size=K, solution=x0)  # sgd(1.0): evosax's default
        p = es.default_params
    else:
        es = A.SimpleGA(population_size=K, solution=x0, std_schedule=optax.constant_schedule(0.1))  # elite_ratio 0.5
        p = es.default_params
        return es, p, es.init(key, jnp.zeros((K, M)), jnp.full((K,), jnp.inf), p)
    st = es.init(key, x0, p)
    return es, p, (st.replace(B=jnp.eye(M)) if strategy == "xnes" else st)


@pytest.mark.parametrize("strategy", fast_first(STRATEGIES))
def test_wiring_matches_evosax_driven_directly_and_learns_a_quadratic(strategy):
    promp = _promp()
    M = promp.mu_w.shape[0]
    target = _target(M)
    mu0, s0 = promp.mu_w, jnp.sqrt(jnp.diag(promp.Sigma_w))
    method = make_method("evosax", K, M, strategy=strategy)
    state = method.init(promp)
    es, p, st = _direct(strategy, K, M)
    loss = lambda W: jnp.sum((W - target) ** 2, axis=-1)  # noqa: E731
    start = float(loss(state.promp.mu_w))
    for i in range(12):
        key = jax.random.fold_in(jax.random.PRNGKey(3), i)
        W, state = method.ask(key, state)
        state, info = method.tell(state, _batch(W, -loss(W)))
        x, st = es.ask(key, st, p)
        if strategy == "simple_ga" and i == 0:  # its first generation: N(0, I), as for the others
            x = jax.random.normal(key, x.shape)
        np.testing.assert_allclose(np.asarray(W), np.asarray(mu0 + s0 * x), rtol=1e-5, atol=1e-5)
        # evosax told what the method tells it (x mapped to w and back, as the method's tell
        # sees it): rounding in that round trip, amplified by CMA-ES's eigendecompositions over
        # the updates, would otherwise be all the comparison measured
        st, _ = es.tell(key, (W - mu0) / s0, loss(W), st, p)
        mean = st.mean if strategy != "simple_ga" else jnp.mean(st.population[jnp.argsort(st.fitness)[: K // 2]], axis=0)
        np.testing.assert_allclose(np.asarray(state.promp.mu_w), np.asarray(mu0 + s0 * mean), rtol=1e-4, atol=1e-4)
        assert np.isfinite(float(info["es_std"]))
    assert float(loss(state.promp.mu_w)) < 0.8 * start, (start, float(loss(state.promp.mu_w)))


def _moments64(strategy, st, n_weights, elites=K // 2):
    """The mean and covariance, in x, of the population a strategy samples next (float64)."""
    f = lambda a: np.asarray(a, np.float64)  # noqa: E731
    eye = np.eye(n_weights)
    if strategy == "cma_es":
        return f(st.mean), f(st.std) ** 2 * f(st.C)
    if strategy == "sep_cma_es":
        return f(st.mean), np.diag(f(st.std) ** 2 * f(st.C))
    if strategy == "open_es":
        return f(st.mean), f(st.std) ** 2 * eye
    if strategy in ("pgpe", "snes"):
        return f(st.mean), np.diag(f(st.std) ** 2)
    if strategy == "xnes":
        B = f(st.B)
        return f(st.mean), f(st.std) ** 2 * B.T @ B
    E = f(st.population)[np.argsort(f(st.fitness), kind="stable")[:elites]]
    return E.mean(0), np.cov(E.T, bias=True) + f(st.std) ** 2 * eye


@pytest.mark.parametrize("strategy", fast_first(STRATEGIES))
def test_the_state_promp_is_the_next_population_mapped_back(strategy):
    """In float64 by hand (mu_w = mu0 + s0 m, Sigma_w = s0 C s0), and against a population of 4096."""
    n = 4096
    promp = make_promp(10, 3, 1, 1.0, mu_w=[0.5, -1.0, 2.0], weight_std=[0.5, 1.0, 2.0])
    mu0 = np.asarray(promp.mu_w, np.float64)
    s0 = np.sqrt(np.diag(np.asarray(promp.Sigma_w, np.float64)))
    method = make_method("evosax", n, 3, strategy=strategy)
    state = method.init(promp)
    for i in range(3):
        W, state = method.ask(jax.random.PRNGKey(i), state)
        state, _ = method.tell(state, _batch(W, -jnp.sum((W - 1.0) ** 2, axis=-1)))
    m, C = _moments64(strategy, state.inner.es_state, 3, n // 2)
    mu_w, Sigma_w = np.asarray(state.promp.mu_w), np.asarray(state.promp.Sigma_w)
    np.testing.assert_allclose(mu_w, mu0 + s0 * m, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(Sigma_w, np.outer(s0, s0) * C, rtol=1e-4, atol=1e-6)
    W, _ = method.ask(jax.random.PRNGKey(9), state)
    W = np.asarray(W, np.float64)
    sd = np.sqrt(np.diag(Sigma_w))
    np.testing.assert_allclose(W.mean(0), mu_w, atol=float(5 * sd.max() / np.sqrt(n)))
    np.testing.assert_allclose(np.cov(W.T), Sigma_w, atol=float(6 * np.sqrt(2 / n) * sd.max() ** 2))


def test_the_scaled_coordinates_by_hand_in_float64():
    promp = _promp(seed=1)
    mu0, s0 = scaled_start(promp)
    mu64 = np.asarray(promp.mu_w, np.float64)
    s64 = np.sqrt(np.diag(np.asarray(promp.Sigma_w, np.float64)))
    np.testing.assert_allclose(np.asarray(s0), s64, rtol=1e-7)
    inner = get_method("evosax")(get_method("evosax").Params(), K, mu64.size).init(promp).inner
    W = np.random.default_rng(2).normal(size=(K, mu64.size))
    x = np.asarray(to_scaled(jnp.asarray(W, jnp.float32), inner), np.float64)
    np.testing.assert_allclose(x, (W - mu64) / s64, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(np.asarray(from_scaled(jnp.asarray(x, jnp.float32), inner)), mu64 + s64 * x, rtol=1e-5, atol=1e-5)
    # the initial state is the initial ProMP (std_init = 1 in every strategy)
    for strategy in STRATEGIES:
        p0 = make_method("evosax", K, mu64.size, strategy=strategy).init(promp).promp
        np.testing.assert_allclose(np.asarray(p0.mu_w), mu64, rtol=1e-6)
        np.testing.assert_allclose(np.asarray(p0.Sigma_w), np.diag(s64**2), rtol=1e-5, atol=1e-7)


def test_xnes_of_the_pinned_evosax_keeps_b_diagonal_and_doubles_std_init():
    """What the docstring says of evosax 0.3.2's xNES (so a new evosax that changes it is noticed)."""
    from evosax.algorithms import xNES

    es = xNES(population_size=16, solution=jnp.zeros(4))
    p = es.default_params.replace(std_init=jnp.asarray(0.5))
    st = es.init(jax.random.PRNGKey(0), jnp.zeros(4), p)
    np.testing.assert_allclose(np.asarray(st.B), 0.5 * np.eye(4))  # sampled std would be 0.25
    x, st = es.ask(jax.random.PRNGKey(1), st, p)
    st, _ = es.tell(jax.random.PRNGKey(1), x, jnp.sum(x**2, axis=1) + x[:, 0] * x[:, 1], st, p)
    B = np.asarray(st.B)
    assert np.all(B[~np.eye(4, dtype=bool)] == 0) and not np.allclose(np.diag(B), 0.5)


@pytest.mark.parametrize("strategy", fast_first(STRATEGIES))
def test_every_strategy_improves_the_synthetic_task(strategy):
    task = dataclasses.replace(get_task("synthetic"), horizon=20)
    search = make_search(task, make_method("evosax", K, task.n_weights, strategy=strategy), MISettings(n_bins=4))
    step = backend.jit(search.iteration)
    state, key, rows = search.init(), jax.random.PRNGKey(0), []
    for i in range(8):
        state, m = step(state, iteration_key(key, i))
        rows.append({k: float(v) for k, v in m.items()})
        assert all(np.isfinite(v) for v in rows[-1].values()), rows[-1]
    assert rows[-1]["mean_traj_reward"] > rows[0]["mean_traj_reward"]
    assert np.all(np.diag(np.asarray(state.promp.Sigma_w)) >= np.asarray(state.floor_var) * (1 - 1e-4))


@pytest.mark.slow  # the fast tier: test_methods.py and the CLI vmap other methods over seeds
@pytest.mark.parametrize("strategy", STRATEGIES)
def test_ask_and_tell_vmapped_over_seeds_match_single_seeds(strategy):
    """Seeds as one program (search.py vmaps ask and tell over S identical initial states): seed 1
    of a pair is seed 1 run alone."""
    promp = _promp(n_dims=2)
    M = promp.mu_w.shape[0]
    target = _target(M)
    method = make_method("evosax", 16, M, strategy=strategy)
    one = method.init(promp)
    pair = jax.tree.map(lambda x: jnp.broadcast_to(x, (2,) + jnp.shape(x)), one)
    ask, tell = jax.jit(jax.vmap(method.ask)), jax.jit(jax.vmap(method.tell))
    returns = lambda W: -jnp.sum((W - target) ** 2, axis=-1)  # noqa: E731
    other = pair  # the same pair with another seed 0: seed 1 must not notice
    for i in range(3):
        keys = jnp.stack([jax.random.PRNGKey(10 * i), jax.random.PRNGKey(10 * i + 1)])
        W2, pair = ask(keys, pair)
        pair, _ = tell(pair, jax.vmap(_batch)(W2, jax.vmap(returns)(W2)))
        Wo, other = ask(keys.at[0].set(jax.random.PRNGKey(99 + i)), other)
        other, _ = tell(other, jax.vmap(_batch)(Wo, jax.vmap(returns)(Wo)))
        np.testing.assert_array_equal(np.asarray(Wo[1]), np.asarray(W2[1]))
        W1, one = method.ask(keys[1], one)
        one, _ = method.tell(one, _batch(W1, returns(W1)))
        if strategy == "cma_es" and i > 0:
            # CMA-ES samples through the eigendecomposition of C, which XLA computes for a batch
            # of matrices with other rounding than for one, and feeds the samples back into C:
            # vmapped and single agree only to rounding that grows with the updates. The exact
            # statement is the one above: a seed's numbers do not depend on the other seed's.
            continue
        np.testing.assert_allclose(np.asarray(W2[1]), np.asarray(W1), rtol=1e-5, atol=1e-5)
    if strategy != "cma_es":
        np.testing.assert_allclose(np.asarray(pair.promp.mu_w[1]), np.asarray(one.promp.mu_w), rtol=1e-4, atol=1e-4)
    np.testing.assert_array_equal(np.asarray(other.promp.mu_w[1]), np.asarray(pair.promp.mu_w[1]))
    assert not np.allclose(np.asarray(pair.promp.mu_w[0]), np.asarray(pair.promp.mu_w[1]))


def test_cmaes_is_the_cma_es_row_under_its_own_name():
    """method=cmaes and method=evosax method.strategy=cma_es are one CMA-ES: the same samples and
    the same means, update after update; cmaes keeps the initial ProMP as given until its first
    update (its committed runs' first rows), evosax maps CMA-ES's N(0, I) back (diagonal)."""
    promp = _promp()
    M = promp.mu_w.shape[0]
    target = _target(M)
    loss = lambda W: jnp.sum((W - target) ** 2, axis=-1)  # noqa: E731
    a, b = make_method("cmaes", K, M), make_method("evosax", K, M, strategy="cma_es")
    sa, sb = a.init(promp), b.init(promp)
    assert sa.promp is promp
    np.testing.assert_array_equal(np.asarray(sb.promp.mu_w), np.asarray(promp.mu_w))
    for i in range(4):
        key = jax.random.fold_in(jax.random.PRNGKey(5), i)
        (Wa, sa), (Wb, sb) = a.ask(key, sa), b.ask(key, sb)
        np.testing.assert_array_equal(np.asarray(Wa), np.asarray(Wb))
        (sa, ia), (sb, ib) = a.tell(sa, _batch(Wa, -loss(Wa))), b.tell(sb, _batch(Wb, -loss(Wb)))
        np.testing.assert_array_equal(np.asarray(sa.promp.mu_w), np.asarray(sb.promp.mu_w))
        assert set(ia) == {"cma_step"} and set(ib) == {"es_std"}


def test_settings_refused_in_one_line():
    P = get_method("evosax").Params
    with pytest.raises(ConfigError, match=r"^strategy='cma': choose one of cma_es, sep_cma_es, open_es, pgpe, snes, xnes, simple_ga$"):
        P(strategy="cma")
    with pytest.raises(ConfigError, match=r"^lr=0.1: strategy simple_ga has no learning rate; leave it auto$"):
        P(strategy="simple_ga", lr=0.1)
    with pytest.raises(ConfigError, match=r"^mutation_std=0.2: only simple_ga takes it, not pgpe; leave it auto$"):
        P(strategy="pgpe", mutation_std=0.2)
    with pytest.raises(ConfigError, match=r"^elite_ratio=1.5: must be in \(0, 1\]$"):
        P(strategy="simple_ga", elite_ratio=1.5)
    with pytest.raises(ConfigError, match=r"^lr=-1: must be > 0$"):
        P(lr=-1)
    for strategy in ("open_es", "pgpe"):
        with pytest.raises(ConfigError, match=rf"^batch=33: strategy {strategy} samples antithetic pairs: the population must be even$"):
            make_method("evosax", 33, 20, strategy=strategy)
    with pytest.raises(ConfigError, match=r"^method.elite_ratio=0.01: leaves 0 elites of batch=64: elite_ratio \* batch must be >= 1$"):
        make_method("evosax", 64, 20, strategy="simple_ga", elite_ratio=0.01)
    make_method("evosax", 64, 20, strategy="simple_ga", elite_ratio=1 / 64)  # one elite is enough
    assert P().variant_suffix() == "-sep_cma_es" and P(strategy="pgpe").variant_suffix() == "-pgpe"


@pytest.mark.slow
@pytest.mark.parametrize(
    "args, message",
    [
        (["method.strategy=cma"], "error: method.strategy='cma': choose one of cma_es, sep_cma_es, open_es, pgpe, snes, xnes, simple_ga"),
        (["method.strategy=simple_ga", "method.lr=0.1"], "error: method.lr=0.1: strategy simple_ga has no learning rate"),
        (["method.strategy=open_es", "batch=33"],
         "error: [synthetic/evosax-open_es/seed0] batch=33: strategy open_es samples antithetic pairs: the population must be even"),
        (["method.strategy=simple_ga", "method.elite_ratio=0.01", "batch=32"],
         "error: [synthetic/evosax-simple_ga/seed0] method.elite_ratio=0.01: leaves 0 elites of batch=32"),
    ],
)
def test_bad_input_on_the_command_line_is_one_line_exit_2(tmp_path, args, message):
    r = run_cli("task=synthetic", "method=evosax", *args, "iterations=2", f"out={tmp_path / 'out'}", timeout=600)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(message), r.stderr
    assert "Traceback" not in r.stderr
    assert not list((tmp_path / "out").glob("*/*/seed*/metrics.jsonl"))


@pytest.mark.slow
def test_strategies_run_with_two_seeds_on_the_command_line(tmp_path):
    """One multirun, n_seeds = 2 (one program per strategy), each seed in its labelled folder."""
    strategies = ("simple_ga", "pgpe")
    r = run_cli("-m", "task=synthetic", "method=evosax", f"method.strategy={','.join(strategies)}", "n_seeds=2",
                "batch=16", "iterations=2", "progress=false", f"out={tmp_path}", timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    for strategy in strategies:
        runs = [metrics(tmp_path / "synthetic" / f"evosax-{strategy}" / f"seed{s}") for s in (0, 1)]
        assert all([row["iteration"] for row in rows] == [0, 1] for rows in runs)
        assert all(np.isfinite(v) for rows in runs for row in rows for v in row.values() if isinstance(v, float))
        assert runs[0][-1]["mean_reward"] != runs[1][-1]["mean_reward"]
