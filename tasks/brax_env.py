"""Brax environments of the physics tasks: the same MJCF, control rate and per-step reward.

    env = tasks.make_brax_env("viapoint")          # TaskEnv(get_task("viapoint"))
    state = jax.jit(env.reset)(jax.random.PRNGKey(0))
    state = jax.jit(env.step)(state, action)       # action [nu] in [-1, 1]

`TaskEnv` is a `brax.envs.base.PipelineEnv` on the "mjx" backend (brax 0.14 API), so brax's
wrappers and trainers (e.g. PPO with episode_length = task.horizon - 1) apply.

- Action a [nu] in [-1, 1] (clipped), in actuator order: joint position targets
  ctrl = rest + task.action_scale * a, held for task.substeps physics steps (n_frames). There
  is no velocity feed-forward here (a policy has no desired velocity).
- Observation [nq + nv + 1]: qpos, qvel and the phase t / (T - 1).
- Reward of step t: `task.step_reward(t, ee_t, a_t, pen_t)`, the very term the ProMP rollout
  gives record t, with ee_t from a fresh `mjx.kinematics` of the new state,
  a_t = (qvel_t - qvel_{t-1}) / control_dt and pen_t the penetration of the contacts found in
  the last substep. Summing over steps 1 .. T-1 gives an episode reward comparable to
  `Rollout.returns` (record 0 only scores targets at phase 0).
- done = 1 once t reaches T - 1. The step t is read off the pipeline state's simulated time
  (t = time / control_dt), so brax's AutoResetWrapper, which restores the first pipeline state
  at done, restarts it too; `state.info["t"]` reports it (int32).
- reset(rng): the rest posture plus uniform noise of +-reset_noise rad (default 0), at rest.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import warnings

from mjx_mips import backend

mjx = backend.mjx()  # before brax, which imports mujoco.mjx too

# What brax 0.14.2 says on every use, about itself and its dependencies, not about this project:
# that its System API is unmaintained, that jaxopt is, and that MJX moved contacts to Data._impl.
for _message in (r"Brax System, piplines and environments are not actively being maintained",
                 r"JAXopt is no longer maintained",
                 r"Accessing `(contact|ncon)` directly from `Data` is deprecated"):
    warnings.filterwarnings("ignore", message=_message)

from brax.envs.base import PipelineEnv, State  # noqa: E402
from brax.io import mjcf  # noqa: E402

from mjx_mips.rollout import check_model, contact_penetration  # noqa: E402
from .base import Task  # noqa: E402


class TaskEnv(PipelineEnv):
    """Brax PipelineEnv (backend "mjx") of a physics task; see the module docstring."""

    def __init__(self, task: Task, reset_noise: float = 0.0, **kwargs):
        if not task.physics:
            raise ValueError(f"task {task.name!r} has no physics model, so it has no Brax environment")
        mj_model = task.load_model()
        self.task = task
        self.layout = check_model(task, mj_model)
        self.reset_noise = float(reset_noise)
        sys = mjcf.load_model(mj_model)
        kwargs.setdefault("backend", "mjx")
        kwargs.setdefault("n_frames", task.substeps)
        super().__init__(sys, **kwargs)
        q0 = np.array(mj_model.qpos0, np.float32)
        q0[list(self.layout.qpos_adr)] = task.rest
        self._q_rest = jnp.asarray(q0)
        self._ctrl_rest = jnp.asarray(np.asarray(task.rest, np.float32)[list(self.layout.act_dim)])
        self._qpos_adr = jnp.asarray(self.layout.qpos_adr)

    def _step_of(self, ps) -> jax.Array:
        """The step (record) index of a pipeline state: its simulated time over control_dt."""
        return jnp.round(ps.time / self.task.control_dt).astype(jnp.int32)

    def _obs(self, ps, t) -> jax.Array:
        phase = jnp.asarray(t, jnp.float32)[None] / (self.task.horizon - 1)
        return jnp.concatenate([ps.qpos, ps.qvel, phase])

    def reset(self, rng: jax.Array) -> State:
        noise = jax.random.uniform(rng, (self.task.n_dims,), minval=-1.0, maxval=1.0) * self.reset_noise
        q = self._q_rest.at[self._qpos_adr].add(noise)
        ps = self.pipeline_init(q, jnp.zeros(self.sys.nv), ctrl=self._ctrl_rest)
        t = jnp.zeros((), jnp.int32)
        zero = jnp.zeros(())
        reward = self.task.step_reward(t, ps.site_xpos[self.layout.site], jnp.zeros(self.sys.nv), zero, ps.qpos, ps.qvel)
        return State(ps, self._obs(ps, t), reward, zero, metrics={}, info={"t": t})

    def step(self, state: State, action: jax.Array) -> State:
        ctrl = self._ctrl_rest + self.task.action_scale * jnp.clip(action, -1.0, 1.0)
        prev = state.pipeline_state
        ps = self.pipeline_step(prev, ctrl)
        t = self._step_of(ps)
        ee = mjx.kinematics(self.sys, ps).site_xpos[self.layout.site]
        acc = (ps.qvel - prev.qvel) / self.task.control_dt
        reward = self.task.step_reward(t, ee, acc, contact_penetration(ps), ps.qpos, ps.qvel)
        done = (t >= self.task.horizon - 1).astype(jnp.float32)
        info = dict(state.info, t=t)
        return state.replace(pipeline_state=ps, obs=self._obs(ps, t), reward=reward, done=done, info=info)
