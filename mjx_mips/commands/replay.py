"""Replay a run's learned motion in plain MuJoCo (C, float64) and compare it with MJX (sim-to-sim).

    python sweeps/replay.py runs/viapoint/mi_em/seed0                     # the mean trajectory
    python sweeps/replay.py runs/*/mi_em_blend/seed0 --samples 16 --out results/replay.md

For each run: the mean trajectory of the distribution at its last checkpoint (and --samples
weight vectors drawn from it with PRNGKey(--seed), as sweeps/export.py draws them) is simulated
twice from the same weights: by the task's own MJX rollout (float32, `mjx_mips.rollout`), and
here with `mujoco.mj_step` in float64 through the same position servos: the same model and
physics timestep (control_dt / substeps), the same initial state (the controlled joints at
q_des[0], the model's qpos0 elsewhere, at rest), the same control law held for `substeps` steps
per record (ctrl = q_des[t] + (kv / kp) qd_des[t] with the task's velocity feed-forward,
`mjx_mips.rollout.controls`), the same records (record t: the state after control step t, the
end effector from the kinematics of that state) and the same penetration (per record the largest,
over its substeps, summed depth of the contacts each step detected at its start). The desired
trajectories are computed in float64 from the same stored weights and basis.

Both are scored by the task's own `score` (so reward and success are one definition), on the
task in effect at the checkpoint (`task.at_iteration`). Reported per run: reward and success in
MJX and in MuJoCo, the largest end-effector distance between the two paths over all records, the
largest joint difference, and the contacts: records with penetration > 0 in each, and MuJoCo's
contacts summed over its physics steps. The table goes to stdout, and with --out to a Markdown
file headed by the command, the machine and the date.

Bad input (a folder that is not a run, a run without a checkpoint, a task without physics, a
--samples outside 0 .. 65535, an --out inside a run folder) is one line on stderr and exit status
2; a damaged run folder 5; an --out that cannot be written 6.
"""
from __future__ import annotations

import pathlib
import sys

import numpy as np

from mjx_mips.commands.common import (CANNOT_WRITE, Parser, Refused, in_path, one_line_refusals, open_run, out_path, prng_seed,
                                      refuse_inside_a_run, run_name, sample_count)
from mjx_mips.experiment import interrupts
from mjx_mips.motion.replay import machine, replay, table


@one_line_refusals
def main(argv=None) -> int:
    p = Parser(description=__doc__.splitlines()[0])
    p.add_argument("runs", type=in_path, nargs="+", help="run folders <out>/<task>/<label>/seed<k> with a checkpoint")
    p.add_argument("--samples", type=sample_count, default=0,
                   help="weight vectors drawn besides the mean (default 0, at most 65535)")
    p.add_argument("--seed", type=prng_seed, default=0, help="the samples' key: PRNGKey(seed), 0 <= seed < 2**32 (default 0)")
    p.add_argument("--out", type=out_path, default=None, help="also write the table to this Markdown file")
    a = p.parse(argv)
    if a.out:
        refuse_inside_a_run(a.out, a.out)
    runs = [open_run(f, physics=True) for f in a.runs]
    results = [(run, replay(run, a.samples, a.seed)) for run in runs]
    text = table(results, a.samples)
    interrupts.check()  # a signal recorded during a lazy import: stop before writing anything
    sys.stdout.write(text)
    if a.out:
        import time

        from mjx_mips.experiment.store import atomic_write

        args = " ".join(sys.argv[1:]) if argv is None else " ".join(argv)
        header = (f"# MJX (float32) against MuJoCo C (float64): the learned motions replayed\n\n"
                  f"Made by `python sweeps/replay.py {args}` on {time.strftime('%Y-%m-%d')}, "
                  f"{machine()}. Each run's mean trajectory at its last checkpoint (and {a.samples} samples, "
                  f"PRNGKey({a.seed})) simulated by the MJX rollout and by mujoco.mj_step through the same servos "
                  "(sweeps/replay.py says how); reward and success by the task's own score of each.\n\n")
        try:
            out = pathlib.Path(a.out)
            out.parent.mkdir(parents=True, exist_ok=True)
            atomic_write(out, (header + text).encode())
        except OSError as e:
            raise Refused(f"cannot write {a.out}: {e.strerror or e}", CANNOT_WRITE) from None
    bad = [run_name(run) for run, r in results if not np.all(r["finite_mjx"])]
    if bad:
        print(f"note: MJX diverged on some rows of {', '.join(bad)}", file=sys.stderr)
    return 0

