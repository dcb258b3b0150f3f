"""Brax environments of the physics tasks: jit reset/step, shapes, finiteness, and that the
per-step reward is the task's (the same terms the ProMP rollout scores)."""
import functools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from brax.envs.base import PipelineEnv

from mjx_mips.backend import compiler_options
from tasks import get_task, make_brax_env

# A planar arm without contacts and the contact-rich task (reach7's environment is the same
# code on another MJCF; compiling it too would add ~30 s on two CPU cores).
NAMES = ["viapoint", "hole"]


@functools.lru_cache(maxsize=None)
def compiled(name):
    """(env, jitted reset, jitted step), built once per task for all tests."""
    env = make_brax_env(name)
    jit = functools.partial(jax.jit, compiler_options=compiler_options())
    return env, jit(env.reset), jit(env.step)


@pytest.mark.filterwarnings("ignore:Brax System")
@pytest.mark.parametrize("name", NAMES)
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


@pytest.mark.filterwarnings("ignore:Brax System")
def test_step_reward_is_the_task_reward_at_a_target_record():
    """At a target record the reward is minus the distance of the simulated end effector."""
    task = get_task("viapoint")
    env, reset, step = compiled("viapoint")
    state = reset(jax.random.PRNGKey(1))
    # jump the step counter to the via-point record: the next step is scored against the via
    t_via = task.target_indices[0]
    state = state.replace(info=dict(state.info, t=jnp.asarray(t_via - 1, jnp.int32)))
    new = step(state, jnp.zeros(env.action_size))
    via = np.array(task.targets[0].point)
    # action 0 holds the rest posture, so the effort term is ~0 and the reward is -distance
    m = task.load_model()
    d = mujoco.MjData(m)
    d.qpos[:] = np.asarray(new.pipeline_state.qpos)
    mujoco.mj_kinematics(m, d)
    ee = d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, task.ee_site)]
    assert float(new.reward) == pytest.approx(-np.linalg.norm(ee - via), abs=1e-5)
    final = step(state.replace(info=dict(state.info, t=jnp.asarray(task.horizon - 2, jnp.int32))), jnp.zeros(env.action_size))
    assert float(final.done) == 1.0


def test_no_brax_env_without_physics():
    with pytest.raises(ValueError, match="no physics"):
        make_brax_env("synthetic")
