"""When does kept exploration pay? The gain in re-learning after a goal appears, against when it appears.

    python sweeps/switch_timing.py --root results/cpu_switch_runs --checkpoints results/switch_checkpoints \\
        --out results/switch_timing --header "..."

Reads the runs of the switch tasks (`viapoint_switch`, `viapoint_switch50`, `viapoint_switch100`:
the same via-point task whose goal at the end starts to count at search iteration S = 20, 50,
100) with `mjx_mips.experiment.results.load_runs`. Per task and method (run label), over seeds:

- iterations (and rollouts, iterations x K) after the switch until the mean trajectory succeeds
  again (mean_traj_success = 1) and until the samples do (success_rate >= 0.5), counted as the
  tables count them (`iterations_to(..., after=S)`: 1 if the first batch scored with the goal
  already succeeds);
- the gain of each method over the reference (default reward_em): the reference's mean minus
  the method's, with the 95% Welch CI of that difference (unpaired: the methods share the seeds'
  keys but not their samples). A seed that never re-succeeds within the run counts as
  horizon + 1 iterations (horizon = iterations run after the switch), a lower bound, and the
  cell says how many seeds were so counted;
- from each seed's checkpoint of the distribution in force at the switch (the state after the
  S updates made on the old reward: the run's own `checkpoints/it<S>.npz` when it ran with
  keep_checkpoints=true, else `--checkpoints` folder <task>/<label>/seed<k>.npz, copied while
  the run passed iteration S), its batch of iteration S re-simulated exactly as the run
  did (the seeds as one program, key fold_in(PRNGKey(seed), S); the re-simulated mean
  trajectory's reward is checked against the logged one): the end-point spread (the RMS distance
  of the samples' end effectors at the last record from their centroid, m), the distance of the
  centroid and of the mean trajectory's end point from the new goal, the samples' median
  distance from it, and the share of samples within 1 cm and 5 cm of it.

Writes <out>.md (tables) and <out>.png (the gain against S, 95% CIs; the end spread against S),
each renamed into place whole. Exit status: 0 written, 2 bad input (an option, a root without
switch runs, a task's label in two roots, a reference not among the runs), 6 --out cannot be
written, 130 interrupted (Ctrl-C or SIGTERM, at any instant: one line).
"""
from __future__ import annotations

import argparse
import pathlib
import sys

from mjx_mips.analysis.switch_timing import endpoint_stats, plot, switch_runs, tables
from mjx_mips.commands.common import Parser, Refused, cannot_write, check_prefix_out, in_path, one_line_refusals, out_path
from mjx_mips.experiment import interrupts
from mjx_mips.experiment.results import finished_only
from mjx_mips.experiment.store import atomic_write


def add_run_arguments(p: argparse.ArgumentParser) -> None:
    """--root and --checkpoints: where the switch runs and their checkpoints at the switch are."""
    p.add_argument("--root", type=in_path, default="results/cpu_switch_runs", help="results root of the switch runs (out=)")
    p.add_argument("--checkpoints", type=in_path, default="results/switch_checkpoints", help="<task>/<label>/seed<k>.npz at the switch")


@one_line_refusals
def main(argv=None) -> int:
    p = Parser(description=__doc__.splitlines()[0])
    add_run_arguments(p)
    p.add_argument("--out", type=out_path, default="results/switch_timing", help="writes <out>.md and <out>.png")
    p.add_argument("--reference", default="reward_em")
    p.add_argument("--header", default="", help="text put above the tables (command, machine, date)")
    p.add_argument("--also", type=in_path, nargs="*", default=[], help="further roots of switch runs (a task's label in one root only)")
    p.add_argument("--tasks", default="", help="these switch tasks alone, comma-separated (default: every one found)")
    a = p.parse_args(argv)
    only = [t for t in a.tasks.split(",") if t]
    ckpts, out = pathlib.Path(a.checkpoints), check_prefix_out(a.out)  # said before the runs are read
    import pandas as pd

    frames, where = [], {}
    for root in map(pathlib.Path, [a.root, *a.also]):
        one = switch_runs(root)
        if only and not one.empty:
            one = one[one.task.isin(only)]
        if one.empty:
            raise Refused(f"no runs of a switch task{' among ' + a.tasks if only else ''} under {root}")
        for key in one.groupby(["task", "label"]).groups:
            if key in where:
                raise Refused(f"{key[0]}/{key[1]} is under both {where[key]} and {root}")
            where[key] = root
        frames.append(one)
    df = finished_only(pd.concat(frames, ignore_index=True))  # a run still being written does not count
    if a.reference not in set(df.label):
        raise Refused(f"--reference={a.reference!r}: the runs have {', '.join(sorted(set(df.label)))}")
    endpoints = {}
    for (task, label), g in df.groupby(["task", "label"]):
        ep = endpoint_stats(where[(task, label)], ckpts, task, label, g)
        if ep is None:
            print(f"note: {task}/{label}: no checkpoints at the switch (kept in its run folders or under {ckpts}); its end points are left out", file=sys.stderr)
        else:
            endpoints[(task, label)] = ep
    md, data = tables(df, a.reference, endpoints)
    text = (f"# When does kept exploration pay? (viapoint_switch at several switch times)\n\n{a.header}\n\n"
            f"Gain = {a.reference}'s mean iterations to re-succeed minus the method's (positive: the method re-learns "
            "faster), ± the 95% Welch CI; a seed that never re-succeeded counts as the horizon + 1 (a lower bound: "
            "such gains are marked censored). Iterations are counted from the first batch scored with the goal "
            "(1 = that batch already succeeds); rollouts = iterations x K.\n\n" + md)
    interrupts.check()  # a signal recorded during a lazy import: stop before writing anything
    try:
        atomic_write(out.with_suffix(".md"), text.encode())
        plot(data, a.reference, out.with_suffix(".png"))
    except OSError as e:
        raise cannot_write(a.out, e) from None
    print(text)
    return 0

