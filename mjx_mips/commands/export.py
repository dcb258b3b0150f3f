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
checkpoint, a --samples outside 0 .. 65535, an unknown --format, an --out inside a run folder other
than its export.<format>) is one line on stderr and exit status 2; a damaged run folder 5; a file
that could not be written (a device, pipe or socket named by --out among them) 6; Ctrl-C 130. Every
file is renamed into place whole, so a kill leaves the previous export or the new one.
"""
from __future__ import annotations

import os
import pathlib

from mjx_mips.commands.common import (CANNOT_WRITE, Parser, Refused, in_path, one_line_refusals, open_run, out_path, prng_seed,
                                      refuse_inside_a_run, refuse_packed_default, refuse_special_file, run_name, sample_count)
from mjx_mips.experiment import interrupts
from mjx_mips.motion.export import FORMATS, export_arrays, write_csv, write_npz


def output_path(out: str | None, run_folder: pathlib.Path, stem: str, fmt: str) -> pathlib.Path:
    """Where the export goes: --out (the format's suffix added if missing; an existing folder gets
    <stem>.<fmt> inside it), by default <run>/export.<fmt>. Raises Refused for a path in any run
    folder (or below it) but the exported run's own export.<fmt> (and the csv's export.json): a
    run's own files (its checkpoint, summary, config, metrics, kept checkpoints) are never
    replaced, nor anything else written among them."""
    if out is None:
        path = run_folder / f"export.{fmt}"
    elif pathlib.Path(out).is_dir():
        path = pathlib.Path(out) / f"{stem}.{fmt}"
    else:
        refuse_special_file(out, out)
        path = pathlib.Path(out)
        if path.suffix != f".{fmt}":
            path = path.with_name(path.name + f".{fmt}")
    for target in [path] + ([path.with_suffix(".json")] if fmt == "csv" else []):
        if target.name.startswith("export.") and os.path.realpath(target.parent) == os.path.realpath(run_folder):
            continue  # the run's own export, the default
        refuse_inside_a_run(out, target, f"export writes beside runs (or <run>/export.{fmt}, the default)")
    return path


@one_line_refusals
def main(argv=None) -> int:
    p = Parser(description=__doc__.splitlines()[0])
    p.add_argument("run", type=in_path, help="a run folder <out>/<task>/<label>/seed<k> with a checkpoint")
    p.add_argument("--samples", type=sample_count, default=0,
                   help="weight vectors drawn besides the mean (default 0, at most 65535)")
    p.add_argument("--seed", type=prng_seed, default=0, help="the samples' key: PRNGKey(seed), 0 <= seed < 2**32 (default 0)")
    p.add_argument("--format", choices=FORMATS, default="npz", help="npz (named arrays) or csv (a tidy table + .json)")
    p.add_argument("--out", type=out_path, default=None, help="the file to write (default: <run>/export.<format>)")
    a = p.parse(argv)
    if a.out is None:
        refuse_packed_default(a.run)
    run = open_run(a.run)
    path = output_path(a.out, pathlib.Path(a.run), run_name(run).replace("/", "-"), a.format)
    arrays = export_arrays(run, a.samples, a.seed)
    interrupts.check()  # a signal recorded during a lazy import: stop before writing anything
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        extra = write_csv(arrays, path) if a.format == "csv" else (write_npz(arrays, path) or None)
    except OSError as e:
        raise Refused(f"cannot write {path}: {e.strerror or e}", CANNOT_WRITE) from None
    also = f" (and {extra})" if extra else ""
    print(f"{path}{also}: {run_name(run)} after {run.iteration} iterations, the mean and {a.samples} samples "
          f"(PRNGKey({a.seed})), {arrays['q_des'].shape[1]} records at dt = {arrays['dt']} s")
    return 0

