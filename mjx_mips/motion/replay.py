"""A run's learned motion replayed in plain MuJoCo (C, float64) and compared with MJX (float32),
through the same position servos (`python sweeps/replay.py`; results/replay.md): `mujoco_paths`
simulates the desired paths of weight vectors W in MuJoCo C, `compare` sets them against MJX's and
against mjx_mips.analysis.replay_bound's bound, `replay` does both for a loaded run.
"""
from __future__ import annotations

import pathlib
from typing import NamedTuple

import numpy as np

from mjx_mips.analysis.replay_bound import rounding_bound


class Paths(NamedTuple):
    """K simulated episodes of T records. q [K, T, nq], qvel [K, T, nv], ee [K, T, 3] (m),
    penetration [K, T] (m), contacts [K, T]: contacts detected in the substeps of each control
    step, summed (0 at record 0)."""

    q: np.ndarray
    qvel: np.ndarray
    ee: np.ndarray
    penetration: np.ndarray
    contacts: np.ndarray


def desired(task, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """q_des, qd_des [K, T, D] in float64 from the task's basis: y = Psi^T w."""
    phi, dphi = (np.asarray(x, np.float64) for x in task.basis())
    Wd = np.asarray(W, np.float64).reshape(W.shape[0], len(task.joints), -1)
    return np.einsum("kdf,tf->ktd", Wd, phi), np.einsum("kdf,tf->ktd", Wd, dphi)


def mujoco_paths(task, W: np.ndarray) -> Paths:
    """Simulate W [K, M] with mujoco.mj_step in float64 (mjx_mips/commands/replay.py says how)."""
    import mujoco

    from mjx_mips.rollout import check_model

    m = task.load_model()
    lay = check_model(task, m)
    q_des, qd_des = desired(task, W)
    u = (q_des + np.asarray(lay.ff_gain) * qd_des)[..., list(lay.act_dim)]  # [K, T, nu]
    K, T = u.shape[:2]
    Q, V, E = np.zeros((K, T, m.nq)), np.zeros((K, T, m.nv)), np.zeros((K, T, 3))
    P, C = np.zeros((K, T)), np.zeros((K, T), np.int64)
    d = mujoco.MjData(m)
    for k in range(K):
        mujoco.mj_resetData(m, d)
        d.qpos[list(lay.qpos_adr)] = q_des[k, 0]
        for t in range(T):
            if t > 0:
                d.ctrl[:] = u[k, t]
                for _ in range(task.substeps):
                    mujoco.mj_step(m, d)  # contacts: detected at the start of this step
                    n = d.ncon
                    dist = d.contact.dist[:n] if n else np.zeros(0)
                    P[k, t] = max(P[k, t], float(np.sum(np.maximum(-dist, 0.0))))
                    C[k, t] += n
            mujoco.mj_kinematics(m, d)
            Q[k, t], V[k, t], E[k, t] = d.qpos, d.qvel, d.site_xpos[lay.site]
    return Paths(Q, V, E, P, C)


def score(task, paths: Paths) -> dict:
    """The task's own score of MuJoCo paths. -> returns [K], success [K]."""
    s = task.score(paths.ee, paths.qvel, paths.penetration, paths.q)
    return {"returns": np.asarray(s.rewards, np.float64).sum(-1), "success": np.asarray(s.success)}


def compare(task, W: np.ndarray) -> dict:
    """MJX against MuJoCo for W [K, M] on task. -> per-row arrays [K]: reward_mjx, reward_mujoco,
    success_mjx, success_mujoco, ee_dev (m, max over records), q_dev (rad, max over records and
    joints), contact_records_mjx, contact_records_mujoco, contacts_mujoco, finite_mjx; and per
    record [K, T]: ee_dev_t, q_dev_t, penetration_mjx, penetration_mujoco (m)."""
    from mjx_mips.motion.export import mjx_paths
    from mjx_mips.rollout import check_model

    mjx = mjx_paths(task, W)
    mj = mujoco_paths(task, W)
    s = score(task, mj)
    qadr = list(check_model(task, task.load_model()).qpos_adr)
    out = {
        "reward_mjx": mjx["returns"].astype(np.float64), "reward_mujoco": s["returns"],
        "success_mjx": mjx["success"], "success_mujoco": s["success"],
        "ee_dev_t": np.linalg.norm(mjx["ee"] - mj.ee, axis=-1), "q_dev_t": np.abs(mjx["q_joints"] - mj.q[..., qadr]).max(-1),
        "penetration_mjx": mjx["penetration"], "penetration_mujoco": mj.penetration,
        "contact_records_mjx": (mjx["penetration"] > 0).sum(-1), "contact_records_mujoco": (mj.penetration > 0).sum(-1),
        "contacts_mujoco": mj.contacts.sum(-1), "finite_mjx": mjx["finite"],
    }
    return out | {"ee_dev": out["ee_dev_t"].max(-1), "q_dev": out["q_dev_t"].max(-1)}


def replay(run, n_samples: int = 0, seed: int = 0) -> dict:
    """compare() of a run's mean (row 0) and samples at its checkpoint's iteration, with the
    rounding bound of the mean's path (`rounding_bound`) as bound_ee / bound_q / first_contact."""
    from mjx_mips.motion.export import weights

    task = run.task.at_iteration(run.iteration)
    W = weights(run.promp, n_samples, seed)
    b = rounding_bound(task, W[0])
    return compare(task, W) | {"bound_ee": float(np.max(b["ee"])), "bound_q": float(np.max(b["q"])), "first_contact": b["first_contact"]}


def _ok(x) -> str:
    return "yes" if bool(x) else "no"


def table(results: list[tuple[object, dict]], n_samples: int) -> str:
    """Markdown: one row per run (its mean trajectory), then, with samples, one row per run of them."""
    head = ("| task | run | iteration | reward MJX | reward MuJoCo | difference | success MJX / MuJoCo | max ee deviation (um) "
            "| its float32 bound (um) | max joint deviation (rad) | its bound (rad) | records in contact MJX / MuJoCo | MuJoCo contacts |")
    lines = [head, "|---" * 13 + "|"]
    for run, r in results:
        free = r["first_contact"] is None
        ee_bound = f"{1e6 * r['bound_ee']:.3g}" if free else f"none: contact from record {r['first_contact']}"
        q_bound = f"{r['bound_q']:.2g}" if free else "none"
        lines.append(f"| {run.task.name} | {run.experiment.name} | {run.iteration} | {r['reward_mjx'][0]:.6f} | {r['reward_mujoco'][0]:.6f} "
                     f"| {abs(r['reward_mjx'][0] - r['reward_mujoco'][0]):.1e} | {_ok(r['success_mjx'][0])} / {_ok(r['success_mujoco'][0])} | {1e6 * r['ee_dev'][0]:.2g} | {ee_bound} "
                     f"| {r['q_dev'][0]:.2g} | {q_bound} | {r['contact_records_mjx'][0]} / {r['contact_records_mujoco'][0]} "
                     f"| {r['contacts_mujoco'][0]} |")
    if n_samples:
        head = ("| task | samples | max \\|reward MJX - MuJoCo\\| | success MJX / MuJoCo / both | ee deviation (um): median, max "
                "| max joint deviation (rad) | samples in contact MJX / MuJoCo | MuJoCo contacts (sum) |")
        lines += ["", head, "|---" * 8 + "|"]
        for run, r in results:
            s = slice(1, None)
            both = int(np.sum(r["success_mjx"][s] == r["success_mujoco"][s]))
            lines.append(f"| {run.task.name} | {n_samples} | {np.max(np.abs(r['reward_mjx'][s] - r['reward_mujoco'][s])):.2g} "
                         f"| {int(r['success_mjx'][s].sum())} / {int(r['success_mujoco'][s].sum())} / agree in {both} "
                         f"| {1e6 * np.median(r['ee_dev'][s]):.2g}, {1e6 * r['ee_dev'][s].max():.2g} | {r['q_dev'][s].max():.2g} "
                         f"| {int((r['contact_records_mjx'][s] > 0).sum())} / {int((r['contact_records_mujoco'][s] > 0).sum())} "
                         f"| {int(r['contacts_mujoco'][s].sum())} |")
    return "\n".join(lines) + "\n"


def machine() -> str:
    import os
    import platform

    import jax
    import mujoco

    from mjx_mips import backend

    v = backend.versions()
    cpu = platform.processor() or platform.machine()
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (f"{cpu}, {os.cpu_count()} cores; Python {platform.python_version()}, JAX {jax.__version__} "
            f"({jax.default_backend()}), mujoco {mujoco.__version__}, mujoco-mjx {v.get('mujoco_mjx')}")
