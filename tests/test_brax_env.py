"""Brax environments of the physics tasks: jit reset/step, shapes, finiteness, and that the
per-step reward is the task's (the same terms the ProMP rollout scores)."""
import functools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from _tiers import fast_first
from brax.envs.base import PipelineEnv

from mjx_mips.backend import compiler_options
from mjx_mips.tasks import get_task, make_brax_env

# A planar arm without contacts and the contact-rich task (reach7's environment is the same
# code on another MJCF; compiling it too would add ~30 s on two CPU cores).
NAMES = ["viapoint", "hole"]


@functools.lru_cache(maxsize=None)
def compiled(name):
    """(env, jitted reset, jitted step), built once per task for all tests."""
    env = make_brax_env(name)
    jit = functools.partial(jax.jit, compiler_options=compiler_options())
    return env, jit(env.reset), jit(env.step)


@pytest.mark.parametrize("name", fast_first(NAMES))
def test_reset_and_step_under_jit(name):
    task = get_task(name)
    env, reset, step = compiled(name)
    assert isinstance(env, PipelineEnv) and env.backend == "mjx"
    m = task.load_model()
    nu, obs_size = m.nu, m.nq + m.nv + 1
    assert env.action_size == nu
    assert env.dt == pytest.approx(task.control_dt)
    state = reset(jax.random.PRNGKey(0))
    assert state.obs.shape == (obs_size,)
    np.testing.assert_allclose(state.obs[: m.nq], task.rest, atol=1e-6)
    rewards = []
    for i in range(4):
        action = jnp.full((nu,), 0.8 if i % 2 else -0.8)
        state = step(state, action)
        assert state.obs.shape == (obs_size,) and state.reward.shape == () and state.done.shape == ()
        assert np.all(np.isfinite(state.obs)) and np.isfinite(state.reward)
        assert int(state.info["t"]) == i + 1 and float(state.done) == 0.0
        assert float(state.obs[-1]) == pytest.approx((i + 1) / (task.horizon - 1))
        rewards.append(float(state.reward))
    assert any(r < 0 for r in rewards)  # effort (and contact) terms are charged every step
    # the arm moved towards rest + action_scale * action
    assert not np.allclose(state.obs[: m.nq], task.rest)


@pytest.mark.slow  # the fast tier: test_reset_and_step_under_jit[viapoint]
def test_step_reward_is_the_task_reward_at_a_target_record():
    """At a target record the reward is minus the distance of the simulated end effector."""
    task = get_task("viapoint")
    env, reset, step = compiled("viapoint")
    state = reset(jax.random.PRNGKey(1))
    # jump the clock to the via-point record: the next step is scored against the via
    t_via = task.target_indices[0]

    def at(state, t):
        return state.replace(pipeline_state=state.pipeline_state.replace(time=jnp.asarray(t * task.control_dt, jnp.float32)))

    state = at(state, t_via - 1)
    new = step(state, jnp.zeros(env.action_size))
    via = np.array(task.targets[0].point)
    # action 0 holds the rest posture, so the effort term is ~0 and the reward is -distance
    m = task.load_model()
    d = mujoco.MjData(m)
    d.qpos[:] = np.asarray(new.pipeline_state.qpos)
    mujoco.mj_kinematics(m, d)
    ee = d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, task.ee_site)]
    assert float(new.reward) == pytest.approx(-np.linalg.norm(ee - via), abs=1e-5)
    final = step(at(state, task.horizon - 2), jnp.zeros(env.action_size))
    assert float(final.done) == 1.0


def test_no_brax_env_without_physics():
    with pytest.raises(ValueError, match="no physics"):
        make_brax_env("synthetic")


@pytest.mark.slow
def test_wrapped_for_training_every_episode_scores_the_via_point_and_ends_on_time():
    """brax.envs.wrappers.training.wrap (episodes, auto-reset, a batch of envs) over 2.5 episodes: done at
    steps 99 and 198, the via-point's distance charged at steps 50, 149 and 248, every episode."""
    from brax.envs.wrappers.training import wrap

    task = get_task("viapoint")
    T1 = task.horizon - 1  # steps per episode
    env = wrap(make_brax_env("viapoint"), episode_length=T1)
    jit = functools.partial(jax.jit, compiler_options=compiler_options())
    reset = jit(env.reset)

    def run(state, _):
        state = env.step(state, jnp.zeros((2, env.action_size)))
        return state, (state.reward, state.done, state.info["t"])

    state = reset(jax.random.split(jax.random.PRNGKey(0), 2))
    via = task.target_indices[0]
    n = 2 * T1 + via + 1  # two and a half episodes: just past the third via-point
    _, (reward, done, t) = jit(lambda s: jax.lax.scan(run, s, None, length=n))(state)
    reward, done, t = np.asarray(reward)[:, 0], np.asarray(done)[:, 0], np.asarray(t)[:, 0]
    steps = np.arange(1, n + 1)
    np.testing.assert_array_equal(np.flatnonzero(done) + 1, [T1, 2 * T1])
    at_via = [via, T1 + via, 2 * T1 + via]
    assert np.all(reward[np.asarray(at_via) - 1] < -0.05)  # 0.1-0.3 m from the via-point, at rest
    others = np.setdiff1d(steps, at_via) - 1
    assert np.all(reward[others] > -1e-3)  # elsewhere only the (small) effort term
    np.testing.assert_array_equal(t[:3], [1, 2, 3])
    assert t[T1] == 1  # the step after the first done starts the next episode


PPO_SCRIPT = r"""
import sys, jax
from mjx_mips import backend
backend.install_device_put_replicated()
from brax.training.agents.ppo import train as ppo
from mjx_mips.tasks import get_task, make_brax_env
task = get_task("viapoint")
make_policy, params, metrics = ppo.train(
    environment=make_brax_env("viapoint"), num_timesteps=1600, episode_length=task.horizon - 1,
    num_envs=4, batch_size=4, num_minibatches=1, unroll_length=8, num_updates_per_batch=1,
    num_evals=2, learning_rate=3e-4, seed=0)
print("reward", float(metrics["eval/episode_reward"]))
"""


@pytest.mark.slow
def test_brax_ppo_trains_on_a_task_for_a_tiny_budget():
    """brax.training's PPO end to end on viapoint (1600 steps, 4 envs), in its own process: it
    jits everything itself, so on jaxlib 0.10 the CPU options go in through XLA_FLAGS there."""
    import os
    import subprocess
    import sys

    from mjx_mips import backend

    env = dict(os.environ, XLA_FLAGS=backend.xla_flags_for_cpu())
    r = subprocess.run([sys.executable, "-c", PPO_SCRIPT], capture_output=True, text=True, env=env, timeout=1200)
    assert r.returncode == 0, r.stderr[-3000:]
    reward = float(r.stdout.split("reward")[-1])
    assert np.isfinite(reward) and reward < 0  # distances are charged: a real episode was scored
