"""Learning-curve tables and plots over seeds, from the run folders that sweeps/run.py writes.

    python sweeps/tabulate.py --root runs --out results/tables

For each task: a Markdown table of methods (run labels) with the mean and 95% Student-t
confidence interval over seeds of the mean trajectory's reward at fixed iterations, the final
success rate, and the iterations each seed needed to reach a success-rate threshold; a PNG of
learning curves with CI bands. For a task whose targets change during the search
(`viapoint_switch`), also the iterations each method needed after the change to reach 50% and
100% success again. The runs are read by `mjx_mips.experiment.results.load_runs`, a DataFrame a
notebook can use too.
"""
from __future__ import annotations

import pathlib

from mjx_mips.analysis.learning_curves import plot_task, switch_of, switch_table, task_table
from mjx_mips.commands.common import (Parser, Refused, cannot_write, fail, in_path, one_line_refusals, out_path, rate,
                                      refuse_inside_a_run)
from mjx_mips.experiment import interrupts
from mjx_mips.experiment.results import load_runs


def parse_at(text: str) -> tuple[int, ...]:
    """'10,25,50' -> (10, 25, 50). Raises Refused (one line) if it is not that."""
    try:
        at = tuple(int(x) for x in text.split(","))
    except ValueError:
        at = ()
    if not at or min(at) < 1:
        raise Refused(f"--at={text!r}: must be comma-separated iteration counts >= 1")
    return at


def known_metric(df, metric: str) -> None:
    """The runs log `metric` as a number (a table averages it: run_id or task are columns too,
    but text). Raises Refused (one line) naming those they do log, if not."""
    if not (metric in df.columns and df[metric].dtype.kind in "biuf"):
        raise Refused(f"--metric={metric!r}: the runs have {', '.join(c for c in df.columns if df[c].dtype.kind == 'f')}")


@one_line_refusals
def main(argv=None) -> int:
    p = Parser(description=__doc__.splitlines()[0])
    p.add_argument("--root", type=in_path, default="runs", help="results root that sweeps/run.py wrote (out=)")
    p.add_argument("--out", type=out_path, default="results/tables", help="folder for the .md tables and .png curves")
    p.add_argument("--metric", default="mean_traj_reward")
    p.add_argument("--at", default="10,25,50", help="iterations to tabulate, comma-separated")
    p.add_argument("--threshold", type=rate, default=0.5, help="success-rate threshold, in (0, 1]")
    p.add_argument("--header", default="", help="text put above every table (command, card, date)")
    a = p.parse_args(argv)
    root, out = pathlib.Path(a.root), pathlib.Path(a.out)
    refuse_inside_a_run(a.out, out)
    df = load_runs(root)
    if df.empty:
        raise Refused(f"no */*/seed*/metrics.jsonl under {root}")
    at = parse_at(a.at)
    known_metric(df, a.metric)
    interrupts.check()  # a signal recorded during a lazy import: stop before writing anything
    try:
        out.mkdir(parents=True, exist_ok=True)
        return write_tables(df, out, a, at)
    except OSError as e:
        return fail(cannot_write(out, e, folder=True))


def write_tables(df, out: pathlib.Path, a, at) -> int:
    """Each task's <task>.md and <task>.png in out, each renamed into place whole. Raises OSError."""
    from mjx_mips.experiment.store import atomic_write

    for task, g in sorted(df.groupby("task")):
        table = task_table(g, a.metric, at, threshold=a.threshold)
        switch = switch_of(task)
        extra = ""
        if switch is not None:
            extra = (f"\n## After the targets change (iteration {switch})\n\nIterations counted from the first "
                     f"iteration scored with the new targets; 100% means every sample of a batch succeeds.\n\n"
                     + switch_table(g, switch))
        atomic_write(out / f"{task}.md", f"# {task}\n\n{a.header}\n\n{table}{extra}".encode())
        plot_task(task, g, out / f"{task}.png", switch=switch)
        print(f"## {task}\n{table}{extra}")
    return 0

