"""How far mi_em_blend's first update after the goal switch moves its mean, against the fit it blends towards.

    python sweeps/blend_step.py --root results/cpu_switch_runs --checkpoints results/switch_checkpoints \\
        --out results/blend_step.md --header "..."

mi_em_blend moves each timestep's marginal towards the reference EM fit (REPS weights, the same
samples) by its relevance e_t, then projects the blended trajectory distribution back through the
basis by least squares (promp.blend_per_timestep). After the switch the reward starts to count the
end point, so the step that matters is the mean's at the last record. For every switch task under
--root with an mi_em_blend run (label --label) and every seed, the batch of iteration S (the first
scored with the new goal) is re-simulated from the checkpoint at the switch
(switch_timing.resimulate_switch, checked against the run's log) and the update made twice from it:
the blend's (what the run did) and its reference fit alone. So is a batch drawn from the same
distribution but scored with the old reward (the variant in force at iteration S - 1, with that
iteration's key: what the updates before the switch saw). Per seed:

- before the switch (the old reward): e_T, the relevance at the last record, and the share of
  the end point's spread each update keeps (the root of the trace of the mean trajectory's
  covariance at the last record, without Sigma_y, after the update over before it), the blend's
  and the reference fit's: what the blend was meant to keep and what it keeps; and what
  blend_per_timestep keeps when the fit it blends towards is the current distribution itself
  (nothing to move towards, so whatever it loses the projection loses: the two independent
  draws mixed by sqrt(1 - e_t) and sqrt(e_t) keep every timestep's variance, but the least-squares
  fit through the basis mixes neighbouring timesteps, whose e_t differ);
- e_t of the switch batch (`mjx_mips.methods.relevance`; how far it is from the logged relevance_mean is noted): its mean
  over timesteps, its value at the last record, and the share of timesteps with e_t >= 0.5;
- the mean trajectory's step at the last record in joint space (rad, norm over the joints): the
  blend's, the reference fit's, and their ratio. Without the projection the ratio would be e_T
  (the marginal at T moves by e_T towards the reference's); the projection ties the last record to
  its neighbours through the overlapping basis functions, where e_t is smaller;
- the distance of the mean trajectory's end effector from the new goal (m): before the update,
  after the blend's, after the reference fit's.

Writes the table (mean ± 95% Student-t CI over seeds) to --out (renamed into place whole) and
prints it. Exit status: 0 written, 2 bad input (no such runs or checkpoints), 6 --out cannot be
written, 130 interrupted (Ctrl-C or SIGTERM, at any instant: one line).
"""
from __future__ import annotations

import pathlib
import sys

import numpy as np

from mjx_mips.analysis.blend_step import first_step, table
from mjx_mips.analysis.learning_curves import switch_of
from mjx_mips.analysis.switch_timing import switch_runs
from mjx_mips.commands.common import Parser, Refused, check_file_out, one_line_refusals, out_path, write_report
from mjx_mips.commands.switch_timing import add_run_arguments


@one_line_refusals
def main(argv=None) -> int:
    p = Parser(description=__doc__.splitlines()[0])
    add_run_arguments(p)
    p.add_argument("--label", default="mi_em_blend", help="the run label of the mi_em_blend runs")
    p.add_argument("--out", type=out_path, default="results/blend_step.md")
    p.add_argument("--header", default="", help="text put above the table (command, machine, date)")
    a = p.parse_args(argv)
    check_file_out(a.out)  # said before the re-simulation, not after
    root, ckpts = pathlib.Path(a.root), pathlib.Path(a.checkpoints)
    df = switch_runs(root)
    df = df[df.label == a.label] if not df.empty else df
    if df.empty:
        raise Refused(f"--label={a.label!r}: no runs of a switch task with that label under {root}")
    results = {}
    for task, g in df.groupby("task"):
        try:
            cols = first_step(root, ckpts, task, a.label, g)
        except ValueError as e:  # a checkpoint not at the switch, a batch unlike the log's, not mi_em_blend
            raise Refused(str(e).splitlines()[0]) from None
        if cols is None:
            print(f"note: {task}/{a.label}: no checkpoints at the switch; left out", file=sys.stderr)
            continue
        results[(task, switch_of(task), len(cols["e_mean"]))] = cols
        moved = np.abs(cols["e_mean"] - cols["e_mean_logged"])
        if moved.max() > 0:
            print(f"note: {task}/{a.label}: the re-computed mean relevance differs from the logged by up to "
                  f"{moved.max():.2g}: e_t is rank-binned MI, which the re-simulation's float rounding can move by whole "
                  "samples (the batch itself matched the log's mean-trajectory rewards)", file=sys.stderr)
    if not results:
        raise Refused(f"no checkpoints at the switch for {a.label} under {root} or {ckpts}")
    text = ("# mi_em_blend's first update after the goal switch, against the fit it blends towards\n\n"
            f"{a.header}\n\nMean ± 95% Student-t CI over seeds. The step is the mean trajectory's at the last record "
            "(joint space); the goal distance is the mean trajectory's end effector from the new goal "
            "(`sweeps/blend_step.py` says how each is made).\n\n" + table(results) + "\n")
    return write_report(text, a.out)

