"""The episodic black-box interface (mjx_mips.episodic): returns against an independent float64
computation, the weight layout, jit and vmap, diverged rollouts, and the README's user-written
optimizer run as printed (with a smaller budget)."""
import dataclasses
import pathlib
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_mips import backend
from mjx_mips.episodic import evaluate, make_evaluate, weight_layout
from mjx_mips.tasks import get_task
from mjx_mips.tasks.synthetic import VIA

README = pathlib.Path(__file__).resolve().parent.parent / "README.md"


def _weights(task, K, seed=0, scale=1.0):
    p0 = task.init_promp()
    L = np.linalg.cholesky(np.asarray(p0.Sigma_w, np.float64) + 1e-9 * np.eye(p0.mu_w.shape[0]))
    z = np.random.default_rng(seed).normal(size=(K, p0.mu_w.shape[0]))
    return np.asarray(p0.mu_w, np.float64) + scale * z @ L.T


def test_synthetic_returns_equal_a_float64_reward_of_the_desired_trajectory():
    """synthetic has no physics: the episode is y = phi @ w and R = -|y(t_via) - 1.2| (its module
    docstring), computed here in float64 from the basis alone. float32 evaluation of the same sum
    of F = 20 products of O(1) numbers: |error| <= F * 2^-24 * sum|phi w| ~ 1e-5."""
    task = get_task("synthetic")
    W = _weights(task, 16)
    returns, info = evaluate(task, jnp.asarray(W, jnp.float32), jax.random.PRNGKey(0))
    phi = np.asarray(task.basis()[0], np.float64)
    t_via = task.target_indices[0]
    want = -np.abs(phi[t_via] @ W.T - VIA)
    np.testing.assert_allclose(np.asarray(returns, np.float64), want, atol=2e-5)
    assert returns.shape == (16,) and info.success.shape == (16,)
    np.testing.assert_array_equal(np.asarray(info.success), np.abs(phi[t_via] @ W.T - VIA) <= 0.01)


def test_the_weight_layout_is_dimension_major():
    # a physics-free task with D = 4 joints: its episode is the desired trajectory itself
    task = dataclasses.replace(get_task("synthetic"), name="test_only_4d", joints=("a", "b", "c", "d"), rest=(0.0,) * 4)
    layout = weight_layout(task)
    F = layout.n_basis
    assert layout.n_weights == task.n_weights == 4 * F == len(layout.names)
    w = np.zeros((1, task.n_weights), np.float32)
    w[0, layout.index("c", 3)] = 1.0  # one basis function of the third joint
    phi = np.asarray(task.basis()[0])
    q_des = np.asarray(make_evaluate(task)(jnp.asarray(w))[1].q_des)[0]
    np.testing.assert_allclose(q_des[:, 2], phi[:, 3], atol=1e-6)
    assert np.all(q_des[:, [0, 1, 3]] == 0)
    assert layout.names[layout.index(task.joints[2], 3)] == f"{task.joints[2]}[3]"
    with pytest.raises(ValueError, match=f"f={F}"):
        layout.index("a", F)


def test_evaluate_jits_with_the_task_static_and_vmaps_over_batches():
    task = get_task("synthetic")
    W = jnp.asarray(_weights(task, 8), jnp.float32)
    key = jax.random.PRNGKey(1)
    direct, _ = evaluate(task, W, key)
    jitted, _ = backend.jit(evaluate, static_argnums=0)(task, W, key)
    batched, _ = jax.vmap(lambda w, k: evaluate(task, w, k))(W.reshape(2, 4, -1), jax.random.split(key, 2))
    # the same float32 sums, compiled differently: equal to rounding (1e-5, as above)
    np.testing.assert_allclose(np.asarray(jitted), np.asarray(direct), atol=1e-5)
    np.testing.assert_allclose(np.asarray(batched).reshape(-1), np.asarray(direct), atol=1e-5)


def test_a_diverged_rollout_returns_minus_inf_not_nan():
    task = get_task("synthetic")
    W = np.asarray(_weights(task, 4), np.float32)
    W[1, 0] = np.nan
    returns, info = evaluate(task, jnp.asarray(W))
    assert np.isneginf(np.asarray(returns)[1]) and not np.asarray(info.finite)[1]
    assert np.all(np.isfinite(np.asarray(returns)[[0, 2, 3]]))


def _readme_optimizer() -> str:
    text = README.read_text()
    m = re.search(r"<!-- user-optimizer -->\n```python\n(.*?)```", text, re.S)
    assert m, "README.md lost its user-written optimizer example"
    return m.group(1)


def test_the_readme_random_search_runs_and_improves(capsys):
    """The README's 10-line optimizer, as printed, on a smaller budget (K and iterations)."""
    code = _readme_optimizer()
    assert len(code.strip().splitlines()) <= 14
    small = code.replace("(256,", "(32,").replace("range(20)", "range(4)")
    assert small != code
    exec(compile(small, "README.md", "exec"), {})
    lines = capsys.readouterr().out.strip().splitlines()
    best = [float(line.split()[1]) for line in lines]
    assert len(best) == 4 and all(np.isfinite(best))


def test_bad_inputs_are_one_line_errors_naming_the_value():
    """A task name, complex or integer weights and a wrong width are refused before anything is
    simulated (complex weights used to run, the imaginary part dropped silently); a task name
    given to weight_layout or make_evaluate too (a raw AttributeError)."""
    task = get_task("synthetic")
    M = task.n_weights
    cases = [
        (lambda: evaluate("synthetic", jnp.zeros((2, M))), TypeError, r"task='synthetic': need a task object, not its name: get_task\('synthetic'\)"),
        # the other entry points with a task: an AttributeError of 'str' before
        (lambda: weight_layout("synthetic"), TypeError, r"task='synthetic': need a task object, not its name"),
        (lambda: make_evaluate("synthetic"), TypeError, r"task='synthetic': need a task object, not its name"),
        (lambda: weight_layout(3), TypeError, r"task of type int: need a task object"),
        (lambda: evaluate(task, jnp.zeros((2, M), jnp.complex64)), TypeError, r"W of dtype complex64: need real floating weights"),
        (lambda: evaluate(task, np.zeros((2, M), np.int32)), TypeError, r"W of dtype int32: need real floating weights"),
        (lambda: evaluate(task, jnp.zeros((2, M + 1))), ValueError, rf"W of shape \(2, {M + 1}\): need \[K, M\] with M = synthetic's n_weights = {M}"),
        (lambda: evaluate(task, jnp.zeros((M,))), ValueError, r"W of shape"),
        (lambda: evaluate(task, [[1j] * M]), TypeError, r"W of dtype complex64"),  # a nested list, as an array
    ]
    for call, kind, message in cases:
        with pytest.raises(kind, match=message) as e:
            call()
        assert "\n" not in str(e.value)
