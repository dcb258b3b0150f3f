"""What several test files build, in one place (no test imports another test): run folders
written without a search, and weights whose motion meets a task's targets.

    fabricate_run(out, "viapoint")                      a finished run folder through the store
    write_metrics_run(root, "toy", "a", 0, [0, 1], [0, .5])  a run folder of bare metrics, by hand
    through_targets(get_task("viapoint"))               weights [M] through the task's targets
    tuning_root, tabulate_root, switch_root, answer_roots, benchmark_records: the study commands' inputs
"""
from __future__ import annotations

import functools
import json
import pathlib

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import yaml

from mjx_mips.promp import condition, least_squares_weights, sample_weights
from mjx_mips.rollout import check_model, make_rollout
from mjx_mips.tasks import get_task

ROOT = pathlib.Path(__file__).resolve().parent.parent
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


def write_bare_run(folder: pathlib.Path, config: dict, rows: list[dict]) -> None:
    """A run folder written by hand as an older or foreign writer would (what the readers must take
    without the store): config.yaml holding config, metrics.jsonl one row a line."""
    folder.mkdir(parents=True)
    (folder / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    (folder / "config.yaml").write_text(yaml.safe_dump(config))


def write_metrics_run(root, task, label, seed, rewards, success):
    """<root>/<task>/<label>/seed<seed>/ by `write_bare_run`, one metrics row per iteration
    (mean_traj_reward = rewards[i], mean_reward one less, success_rate = success[i])."""
    rows = [
        {"iteration": i, "rollouts": 8 * (i + 1), "mean_traj_reward": r, "mean_reward": r - 1.0, "success_rate": s}
        for i, (r, s) in enumerate(zip(rewards, success))
    ]
    write_bare_run(root / task / label / f"seed{seed}", {"task": task, "seed": seed, "batch": 8, "method": {"name": label, "epsilon": 0.5}},
                   rows)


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


# ---- the study commands' inputs, made up
def tuning_root(root: pathlib.Path, shift: float = 0.0) -> pathlib.Path:
    """Runs of two values of pi2's h on one task, two seeds, three iterations (choose_knob,
    compare_k); shift moves every reward (another input, other outputs)."""
    for label, final in (("pi2-h3", -0.5), ("pi2-h10", -0.3)):
        for seed in (0, 1):
            r = final + shift + 0.01 * seed
            write_metrics_run(root, "toy", label, seed, [-1.0, r - 0.1, r], [0.0, 0.2, 0.4 + 0.1 * seed])
    return root


def tabulate_root(root: pathlib.Path, seeds: int) -> pathlib.Path:
    """tests/test_tabulate.py's kind of run folders: two labels of one task, `seeds` seeds."""
    for seed in range(seeds):
        write_metrics_run(root, "toy", "a", seed, [0.0, 1.0 + seed, 4.0 + seed], [0.0, 0.1 * seed, 0.2 + 0.3 * seed])
    write_metrics_run(root, "toy", "b", 0, [-1.0, -1.0, -1.0], [0.0, 0.0, 0.0])
    return root


def switch_root(root: pathlib.Path, late: int) -> pathlib.Path:
    """Finished runs of viapoint_switch (the goal counts from iteration 20), 24 iterations, two
    labels of two seeds, the mean succeeding again `late` iterations into the switch (one seed of
    "m" never); no checkpoints at the switch (switch_timing leaves the end points out)."""
    S, n = 20, 24
    for label, firsts in (("reward_em", [S + late, S + late + 1]), ("m", [S + 1, None])):
        for seed, first in enumerate(firsts):
            rows = []
            for i in range(n):
                ok = i < S or (first is not None and i >= first)
                rows.append({"iteration": i, "rollouts": 8 * (i + 1), "mean_traj_reward": float(ok) - 1.0,
                             "mean_traj_success": float(ok), "success_rate": 0.6 if ok else 0.4})
            write_bare_run(root / "viapoint_switch" / label / f"seed{seed}",
                           {"task": "viapoint_switch", "seed": seed, "batch": 8, "iterations": n, "method": {"name": label}}, rows)
    return root


def benchmark_records(path: pathlib.Path, n: int) -> pathlib.Path:
    """The first n records of results/benchmarks.json (as sweeps/bench.py wrote them), as a file."""
    path.write_text(json.dumps(json.loads((ROOT / "results" / "benchmarks.json").read_text())[:n], indent=1) + "\n")
    return path


def answer_roots(root: pathlib.Path, m_first: int, batch: int = 8) -> dict[str, pathlib.Path]:
    """Finished runs of mi_answer's study at K = batch, made up: viapoint_switch100 and 200
    (reward_em and "m", four seeds each, re-succeeding 2 to 30 iterations after the switch) and
    the fixed tasks viapoint and reach7 (the same labels, two seeds, the mean succeeding from
    iteration 5, and m_first for "m"). -> {"switch": root, "fixed": root}."""
    def write(part, task, label, seed, rows):
        write_bare_run(root / part / task / label / f"seed{seed}",
                       {"task": task, "seed": seed, "batch": batch, "iterations": len(rows), "method": {"name": label}}, rows)

    for label, after in (("reward_em", [3, 20, 8, 12]), ("m", [2, 4, 6, 30])):
        for S in (100, 200):
            for seed, n in enumerate(after):
                write("switch", f"viapoint_switch{S}", label, seed, [
                    {"iteration": i, "rollouts": batch * (i + 1), "mean_traj_reward": 0.0, "success_rate": 0.8,
                     "mean_traj_success": float(i < S or i >= S + n - 1)} for i in range(S + 25)])
        for task in ("viapoint", "reach7"):
            for seed in range(2):
                first = 5 if label == "reward_em" else m_first
                write("fixed", task, label, seed, [
                    {"iteration": i, "rollouts": batch * (i + 1), "mean_traj_reward": 0.0, "mean_traj_success": float(i >= first - 1),
                     "success_rate": 0.9 if i >= first - 1 else 0.1} for i in range(20)])
    return {"switch": root / "switch", "fixed": root / "fixed"}
