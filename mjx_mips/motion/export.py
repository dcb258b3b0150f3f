"""A run's learned motion, exported (`python sweeps/export.py`): the desired joint paths of the
mean and of samples of the final distribution, their MJX simulation, and what a replay elsewhere
needs (the servo commands, gains, initial state and hold convention: `servo_law`), as arrays
(`export_arrays`), an npz (`write_npz`) or a tidy csv with a JSON sidecar (`write_csv`). The
command's docstring lists every array and its shape.
"""
from __future__ import annotations

import json
import pathlib

import numpy as np

FORMATS = ("npz", "csv")


def weights(promp, n_samples: int, seed: int = 0) -> np.ndarray:
    """The mean weights and n samples of promp drawn with PRNGKey(seed). -> W [1 + n, M] float32."""
    import jax

    from mjx_mips.promp import sample_weights

    W = np.asarray(promp.mu_w, np.float32)[None]
    if n_samples:
        W = np.concatenate([W, np.asarray(sample_weights(promp, jax.random.PRNGKey(seed), n_samples), np.float32)])
    return W


def mjx_paths(task, W: np.ndarray) -> dict:
    """The task's own MJX rollout of W [S, M] (`mjx_mips.rollout.make_rollout`), as NumPy arrays:
    the Rollout's fields, plus qd_joints [S, T, D] (the controlled joints' velocities)."""
    from mjx_mips.rollout import check_model, make_rollout

    ro = make_rollout(task)(W)
    out = {k: np.asarray(v) for k, v in ro._asdict().items()}
    m = task.load_model()
    out["qd_joints"] = out["qvel"][..., list(check_model(task, m).dof_adr)] if m is not None else out["qvel"]
    return out


HOLD = ("record 0 is the initial state (qpos0, at rest); for t >= 1, ctrl[:, t] is applied and held for "
        "substeps mj_step calls, after which the state is record t; ctrl[:, 0] is never applied")


def servo_law(task, q_des: np.ndarray, qd_des: np.ndarray) -> dict:
    """What drives the task's servos, for a replay from the export alone: ctrl [S, T, nu] as the
    rollout computes it (`mjx_mips.rollout.controls`), the actuators' names, kp, kv, qpos0 [S, nq],
    substeps, physics_dt, hold, mjcf and its digest. Empty for a task without physics."""
    import mujoco

    from mjx_mips.backend import model_fingerprint
    from mjx_mips.rollout import check_model, controls, servo_gains

    m = task.load_model()
    if m is None:
        return {}
    lay = check_model(task, m)
    kp, kv = servo_gains(m)
    qpos0 = np.tile(np.asarray(m.qpos0, np.float64), (q_des.shape[0], 1))
    qpos0[:, list(lay.qpos_adr)] = q_des[:, 0]
    return {
        "ctrl": np.asarray(controls(q_des, qd_des, lay)),
        "actuators": np.array([mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in range(m.nu)]),
        "kp": kp, "kv": kv,
        "qpos0": qpos0, "substeps": int(task.substeps), "physics_dt": float(m.opt.timestep), "hold": HOLD,
        "mjcf": pathlib.Path(getattr(task, "xml_path", "")).name, "mjcf_sha1": model_fingerprint(m),
    }


def export_arrays(run, n_samples: int, seed: int = 0) -> dict:
    """Everything the export holds (mjx_mips/commands/export.py lists it), as named arrays and scalars."""
    task = run.task.at_iteration(run.iteration)  # the targets in effect at the checkpoint
    W = weights(run.promp, n_samples, seed)
    sim = mjx_paths(task, W)
    T = sim["q_des"].shape[1]
    return servo_law(task, sim["q_des"], sim["qd_des"]) | {
        "q_des": sim["q_des"], "qd_des": sim["qd_des"], "q_sim": sim["q_joints"], "qd_sim": sim["qd_joints"],
        "ee_sim": sim["ee"], "W": W, "returns": sim["returns"], "success": sim["success"],
        "joints": np.array(task.joints), "time": np.arange(T) * task.control_dt, "dt": float(task.control_dt),
        "task": run.task.name, "run": run.experiment.name, "iteration": int(run.iteration),
        "sample_seed": int(seed), "n_samples": int(n_samples),
    }


def write_npz(arrays: dict, path: pathlib.Path) -> None:
    """The arrays as one npz, renamed into place whole (a kill leaves the previous file)."""
    import io

    from mjx_mips.experiment.store import atomic_write

    buf = io.BytesIO()
    np.savez(buf, **{k: np.asarray(v) for k, v in arrays.items()})
    atomic_write(path, buf.getvalue())


def csv_table(arrays: dict):
    """The tidy table: a row per (sample, t). -> pandas DataFrame."""
    import pandas as pd

    S, T, _ = arrays["q_des"].shape
    cols = {"sample": np.repeat(np.arange(S), T), "t": np.tile(np.arange(T), S), "time": np.tile(arrays["time"], S)}
    for field in ("q_des", "qd_des", "q_sim", "qd_sim"):
        for d, joint in enumerate(arrays["joints"]):
            cols[f"{field}_{joint}"] = arrays[field][:, :, d].reshape(-1)
    for a, axis in enumerate("xyz"):
        cols[f"ee_{axis}"] = arrays["ee_sim"][:, :, a].reshape(-1)
    for a, name in enumerate(arrays.get("actuators", ())):
        cols[f"ctrl_{name}"] = arrays["ctrl"][:, :, a].reshape(-1)
    return pd.DataFrame(cols)


def csv_sidecar(arrays: dict) -> dict:
    keys = ("task", "run", "iteration", "dt", "sample_seed", "n_samples", "substeps", "physics_dt", "hold", "mjcf", "mjcf_sha1")
    listed = {k: np.asarray(arrays[k]).tolist() for k in ("actuators", "kp", "kv", "qpos0") if k in arrays}
    return {k: arrays[k] for k in keys if k in arrays} | listed | {
        "joints": [str(j) for j in arrays["joints"]],
        "returns": [float(r) for r in arrays["returns"]], "success": [bool(s) for s in arrays["success"]],
        "units": "rad, rad/s, m, s; sample 0 is the mean trajectory, 1..n_samples draws with PRNGKey(sample_seed)",
    }


def write_csv(arrays: dict, path: pathlib.Path) -> pathlib.Path:
    """path (.csv) and its sidecar (.json), each renamed into place whole; the sidecar names its
    table's sha256 (`csv_sha256`), so that a pair a kill left between the two renames (the new
    table beside the old sidecar) is told from a matching one. -> the sidecar's path."""
    import hashlib

    from mjx_mips.experiment.store import atomic_write

    table = csv_table(arrays).to_csv(index=False, float_format="%.9g").encode()
    atomic_write(path, table)
    side = path.with_suffix(".json")
    sidecar = csv_sidecar(arrays) | {"csv_sha256": hashlib.sha256(table).hexdigest()}
    atomic_write(side, (json.dumps(sidecar, indent=1) + "\n").encode())
    return side
