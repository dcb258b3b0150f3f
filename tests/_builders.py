"""What several test files build, in one place (no test imports another test): run folders
written without a search, and weights whose motion meets a task's targets.

    fabricate_run(out, "viapoint")                      a finished run folder through the store
    write_metrics_run(root, "toy", "a", 0, [0, 1], [0, .5])  a run folder of bare metrics, by hand
    through_targets(get_task("viapoint"))               weights [M] through the task's targets
"""
from __future__ import annotations

import functools
import json

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import yaml

from mjx_mips.promp import condition, least_squares_weights, sample_weights
from mjx_mips.rollout import check_model, make_rollout
from mjx_mips.tasks import get_task

K = 8  # the tests' batch: one shape, one compile per task


@functools.lru_cache(maxsize=None)
def rollout_fn(name):
    """The task's jitted rollout, made once per session (each new one would compile again)."""
    return make_rollout(get_task(name))


def fabricate_run(out, task_name, method="mi_em", iterations=1):
    """A finished run folder written through the store, its distribution a moving one (the mean
    moved to a sample of the initial distribution), without running a search. -> its folder."""
    from mjx_mips.experiment.config import experiment_from_config
    from mjx_mips.experiment.store import RunFolder
    from mjx_mips.methods import get_method

    exp = experiment_from_config({"task": task_name, "batch": K, "iterations": iterations, "out": str(out), "progress": False}, method)
    task = get_task(task_name)
    pm = task.init_promp()
    pm = pm._replace(mu_w=sample_weights(pm, jax.random.PRNGKey(7), 1)[0], Sigma_w=0.25 * pm.Sigma_w)
    state = get_method(method)(exp.params, K, task.n_weights).init(pm)
    f = RunFolder(exp)
    f.acquire()
    try:
        f.begin(state)
        for i in range(iterations):
            f.append({"iteration": i, "rollouts": K * (i + 1), "mean_traj_reward": 0.0})
        f.checkpoint(state, iterations)
        f.finish({"task": task_name, "final": {}})
    finally:
        f.close()
        f.release()
    return exp.folder


def write_metrics_run(root, task, label, seed, rewards, success):
    """<root>/<task>/<label>/seed<seed>/ holding a config.yaml and one metrics row per iteration
    (mean_traj_reward = rewards[i], mean_reward one less, success_rate = success[i]), written by
    hand as an older or foreign writer would: what the readers must take without the store."""
    folder = root / task / label / f"seed{seed}"
    folder.mkdir(parents=True)
    rows = [
        {"iteration": i, "rollouts": 8 * (i + 1), "mean_traj_reward": r, "mean_reward": r - 1.0, "success_rate": s}
        for i, (r, s) in enumerate(zip(rewards, success))
    ]
    (folder / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    (folder / "config.yaml").write_text(yaml.safe_dump({"task": task, "seed": seed, "batch": 8, "method": {"name": label, "epsilon": 0.5}}))


def inverse_kinematics(m, site, target, q, iters=100):
    """Damped least-squares IK of a site position (float64 MuJoCo). -> q [nq]."""
    d = mujoco.MjData(m)
    q = np.array(q, np.float64)
    for _ in range(iters):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        err = np.asarray(target) - d.site_xpos[site]
        J = np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, J, None, site)
        q = q + J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(3), err)
    return q


def through_targets(task, shift=(0.0, 0.0, 0.0), ilc_steps=2):
    """Weights [M] of a trajectory through the task's targets (moved by `shift`): the initial
    ProMP conditioned on IK postures at the target records, then `ilc_steps` steps of
    iterative learning control (w += least-squares fit of the joint tracking error)."""
    m = task.load_model()
    lay = check_model(task, m)
    pm, q = task.init_promp(), np.array(task.rest)
    for tg, i in zip(task.targets, task.target_indices):
        q = inverse_kinematics(m, lay.site, np.add(tg.point, shift), q)
        pm = condition(pm, i, jnp.asarray(q, jnp.float32), 1e-6 * jnp.eye(task.n_dims))
    w = pm.mu_w
    ref = pm.phi @ w.reshape(task.n_dims, -1).T  # [T, D]
    for _ in range(ilc_steps):
        ro = rollout_fn(task.name)(jnp.tile(w, (K, 1)))
        w = w + least_squares_weights((ref - ro.q_joints[0])[None], pm.phi)[0]
    return w
