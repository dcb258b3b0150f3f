"""Export a run's learned motion: desired joint trajectories at the control rate, and their MJX paths.

    python sweeps/export.py runs/viapoint/mi_em/seed0                      # -> <run>/export.npz
    python sweeps/export.py runs/viapoint/mi_em/seed0 --samples 8 --format csv --out motion.csv

Row 0 is the mean trajectory of the search distribution at the run's last checkpoint (the learned
one once the run finished), rows 1..N are N weight vectors drawn from it with
`jax.random.PRNGKey(--seed)` (default 0): w ~ N(mu_w, Sigma_w) as `mjx_mips.promp.sample_weights`
draws them, so the same command exports the same samples. For each row, at the T control records
t = 0 .. T-1 (time t * control_dt):

    q_des, qd_des [S, T, D]   desired joint positions (rad) and velocities (rad/s), Psi^T w
    q_sim, qd_sim [S, T, D]   the controlled joints as the task's MJX rollout tracked them
    ee_sim [S, T, 3]          the end-effector site (m)
    W [S, M]                  the weight vectors; returns [S], success [S]: the task's score in MJX

and what a replay elsewhere needs besides the task's MJCF (`mjcf`, `mjcf_sha1`: the file under
tasks/assets/ and the digest of the compiled model), so that no other source has to be read:

    ctrl [S, T, nu]           the position servos' command, as the rollout gave it: ctrl = q_des +
                              (kv / kp) qd_des with velocity feed-forward (else q_des), per
                              actuator (`actuators` [nu], in the model's order)
    kp, kv [nu]               the servos' gains (force = kp (ctrl - q) - kv qd)
    qpos0 [S, nq]             the initial state: the model's qpos0, the controlled joints at
                              q_des[:, 0]; velocities zero
    substeps, physics_dt      physics steps per record, and the MJCF's timestep (s)
    hold                      the convention, in words: record 0 is the initial state; for t >= 1,
                              ctrl[:, t] is applied and held for `substeps` mj_step calls, after
                              which the state is record t (ctrl[:, 0] is never applied)

so that `mj_resetData; qpos = qpos0; for t in 1..T-1: ctrl = ctrl[t], mj_step x substeps`
reproduces q_sim to float32 rounding (tests/test_export.py does exactly that).

npz: those arrays by name, plus joints [D] (str), time [T] (s), dt (control_dt, s), task, run
(<task>/<label>/seed<k>), iteration (of the checkpoint), sample_seed, n_samples.
csv: one tidy table, a row per (sample, t): sample (0 = the mean), t, time, then per joint j
q_des_<j>, qd_des_<j>, q_sim_<j>, qd_sim_<j>, then ee_x, ee_y, ee_z, then per actuator a
ctrl_<a>; the scalars of the npz (and joints, returns, success, actuators, kp, kv, qpos0,
substeps, physics_dt, hold, mjcf) go into a JSON file beside it (same name, .json), with the
table's sha256 (csv_sha256): the two are renamed into place one after the other, so a kill
between them leaves a new table beside the old JSON, which that digest tells.

A task without physics exports q_sim = q_des, qd_sim = qd_des and ee_sim = its first three
dimensions, as its rollout defines them. Bad input (a folder that is not a run, a run without a
checkpoint, a negative --samples, an unknown --format, an --out inside a run folder other than
its export.<format>) is one line on stderr and exit status 2; a damaged run folder 5; a file that could
not be written 6; Ctrl-C 130. Every file is renamed into place whole, so a kill leaves the
previous export or the new one.
"""
from __future__ import annotations

from mjx_mips.experiment import interrupts  # the standard library only


import json
import pathlib
import sys

import numpy as np

from mjx_mips.commands.common import Parser, Refused, fail, non_negative, open_run, prng_seed, run_name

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

    from mjx_mips.rollout import check_model, controls, model_fingerprint, servo_gains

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
    """Everything the export holds (see the module docstring), as named arrays and scalars."""
    task = run.task.at_iteration(run.iteration)  # the targets in effect at the checkpoint
    W = weights(run.promp, n_samples, seed)
    sim = mjx_paths(task, W)
    T = sim["q_des"].shape[1]
    return servo_law(task, sim["q_des"], sim["qd_des"]) | {
        "q_des": sim["q_des"], "qd_des": sim["qd_des"], "q_sim": sim["q_joints"], "qd_sim": sim["qd_joints"],
        "ee_sim": sim["ee"], "W": W, "returns": sim["returns"], "success": sim["success"],
        "joints": np.array(task.joints), "time": np.arange(T) * task.control_dt, "dt": float(task.control_dt),
        "task": run.task.name, "run": run_name(run), "iteration": int(run.iteration),
        "sample_seed": int(seed), "n_samples": int(n_samples),
    }


def write_npz(arrays: dict, path: pathlib.Path) -> None:
    """The arrays as one npz, renamed into place whole (a kill leaves the previous file)."""
    import io

    from mjx_mips.experiment.store import atomic_write

    buf = io.BytesIO()
    np.savez(buf, **{k: np.asarray(v) for k, v in arrays.items()})
    atomic_write(path, buf.getvalue())


def output_path(out: str | None, run_folder: pathlib.Path, stem: str, fmt: str) -> pathlib.Path:
    """Where the export goes: --out (the format's suffix added if missing; an existing folder gets
    <stem>.<fmt> inside it), by default <run>/export.<fmt>. Raises Refused for a path inside a run
    folder other than its export.<fmt> (and the csv's export.json): the run's own files (its
    checkpoint, summary, config, metrics, kept checkpoints) are never replaced, nor anything
    else written among them."""
    if out is None:
        path = run_folder / f"export.{fmt}"
    elif pathlib.Path(out).is_dir():
        path = pathlib.Path(out) / f"{stem}.{fmt}"
    else:
        path = pathlib.Path(out)
        if path.suffix != f".{fmt}":
            path = path.with_name(path.name + f".{fmt}")
    for target in [path] + ([path.with_suffix(".json")] if fmt == "csv" else []):
        here = target.resolve().parent
        in_run = (here / "config.yaml").exists() and not target.name.startswith("export.")
        kept = here.name == "checkpoints" and (here.parent / "config.yaml").exists()
        if in_run or kept or here.name.endswith((".partial", ".old")):
            raise Refused(f"--out={out}: {target} is inside a run folder, whose files are the run's; export writes "
                          f"beside runs (or <run>/export.{fmt}, the default)")
    return path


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


def main(argv=None) -> int:
    p = Parser(description=__doc__.splitlines()[0])
    p.add_argument("run", help="a run folder <out>/<task>/<label>/seed<k> with a checkpoint")
    p.add_argument("--samples", type=non_negative, default=0, help="weight vectors drawn besides the mean (default 0)")
    p.add_argument("--seed", type=prng_seed, default=0, help="the samples' key: PRNGKey(seed), 0 <= seed < 2**32 (default 0)")
    p.add_argument("--format", choices=FORMATS, default="npz", help="npz (named arrays) or csv (a tidy table + .json)")
    p.add_argument("--out", default=None, help="the file to write (default: <run>/export.<format>)")
    try:
        a = p.parse(argv)
        run = open_run(a.run)
        path = output_path(a.out, pathlib.Path(a.run), run_name(run).replace("/", "-"), a.format)
    except Refused as e:
        return fail(e)
    arrays = export_arrays(run, a.samples, a.seed)
    interrupts.check()  # a signal recorded during a lazy import: stop before writing anything
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        extra = write_csv(arrays, path) if a.format == "csv" else (write_npz(arrays, path) or None)
    except OSError as e:
        print(f"error: cannot write {path}: {e.strerror or e}", file=sys.stderr)
        return 6
    also = f" (and {extra})" if extra else ""
    print(f"{path}{also}: {run_name(run)} after {run.iteration} iterations, the mean and {a.samples} samples "
          f"(PRNGKey({a.seed})), {arrays['q_des'].shape[1]} records at dt = {arrays['dt']} s")
    return 0

