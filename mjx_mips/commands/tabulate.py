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

from mjx_mips.experiment import interrupts  # the standard library only


import argparse
import math
import pathlib
import sys

import numpy as np

from mjx_mips.experiment.results import iterations_to, load_runs, mean_ci, value_at
from mjx_mips.commands.common import CANNOT_WRITE


def fmt_mean_ci(mean: float, half: float, digits: int = 3) -> str:
    """'mean ± half' (half to 2 digits); the mean alone where there is no interval (one seed)."""
    if math.isnan(half):
        return f"{mean:.{digits}g}"
    return f"{mean:.{digits}g} ± {half:.2g}"


def print_and_write(text: str, out: str | None) -> None:
    """A report to stdout and, if `out` is given, atomically to that file (no half-written file)."""
    print(text)
    if out:
        from mjx_mips.experiment.store import atomic_write

        atomic_write(pathlib.Path(out), text.encode())


def _reached(runs, metric: str, threshold: float, after: int = 0) -> str:
    its = [iterations_to(r, metric, threshold, after) for _, r in runs]
    got = [i for i in its if i is not None]
    n = len(its)
    return f"{fmt_mean_ci(*mean_ci(got))} ({len(got)}/{n} seeds)" if got else f"never (0/{n})"


def task_table(df, metric: str = "mean_traj_reward", at=(10, 25, 50), success: str = "success_rate",
               threshold: float = 0.5, mean_success: str = "mean_traj_success") -> str:
    """Markdown table of one task's runs (df rows of one task): rows are labels, cells mean ± 95% CI over seeds."""
    n_iter = int(df.iteration.max()) + 1
    cols = [c for c in at if c < n_iter] + [n_iter]
    with_mean = mean_success in df.columns
    head = (["method", "seeds"] + [f"{metric} @ it {c}" for c in cols] + [f"final {success}", f"iterations to {success} >= {threshold:g}"]
            + (["iterations until the mean trajectory succeeds"] if with_mean else []))
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for label, g in sorted(df.groupby("label")):
        runs = list(g.groupby("seed"))
        cells = [label, str(len(runs))]
        cells += [fmt_mean_ci(*mean_ci([value_at(r, metric, c) for _, r in runs])) for c in cols]
        cells.append(fmt_mean_ci(*mean_ci([value_at(r, success, n_iter) for _, r in runs]), digits=2))
        cells.append(_reached(runs, success, threshold))
        if with_mean:
            cells.append(_reached(runs, mean_success, 1.0))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def switch_table(df, switch: int, success: str = "success_rate", mean_success: str = "mean_traj_success") -> str:
    """After the targets change at iteration `switch`: iterations until the samples reach 50% and
    100% success again, and until the mean trajectory succeeds again."""
    head = ["method", "seeds", f"{success} just before", f"{success} at the switch", "iterations to 50% after",
            "iterations to 100% after", "mean trajectory: iterations to success after", f"final {success}"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for label, g in sorted(df.groupby("label")):
        runs = list(g.groupby("seed"))
        before = [value_at(r, success, switch) for _, r in runs]
        at = [value_at(r, success, switch + 1) for _, r in runs]
        final = [float(r.sort_values("iteration")[success].iloc[-1]) for _, r in runs]
        mean_after = _reached(runs, mean_success, 1.0, switch) if mean_success in g.columns else "-"
        lines.append("| " + " | ".join([label, str(len(runs)), fmt_mean_ci(*mean_ci(before), digits=2), fmt_mean_ci(*mean_ci(at), digits=2),
                                        _reached(runs, success, 0.5, switch), _reached(runs, success, 1.0, switch),
                                        mean_after, fmt_mean_ci(*mean_ci(final), digits=2)]) + " |")
    return "\n".join(lines) + "\n"


def plot_task(task: str, df, path: pathlib.Path, metrics=("mean_reward", "mean_traj_reward", "success_rate"), switch=None):
    """Learning curves (mean and 95% CI band over seeds) against rollouts used, one panel a metric."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(metrics), figsize=(5 * len(metrics), 3.6))
    for ax, metric in zip(np.atleast_1d(axes), metrics):
        for label, g in sorted(df.groupby("label")):
            by_it = g.groupby("iteration")
            x = by_it.rollouts.first().to_numpy()
            stats = [mean_ci(v.to_numpy()) for _, v in by_it[metric]]
            m = np.array([s[0] for s in stats])
            h = np.nan_to_num(np.array([s[1] for s in stats]))
            ax.plot(x, m, label=f"{label} ({g.seed.nunique()})")
            ax.fill_between(x, m - h, m + h, alpha=0.2)
        if switch is not None:
            ax.axvline(df[df.iteration == switch].rollouts.min(), color="k", ls=":", lw=1)
        ax.set_xlabel("rollouts")
        ax.ticklabel_format(axis="x", style="sci", scilimits=(0, 4))  # 4e5 rollouts would overlap
        ax.set_title(metric)
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].legend(fontsize=8)
    fig.suptitle(f"{task}: mean and 95% CI over seeds")
    fig.tight_layout()
    from mjx_mips.experiment.store import atomic_savefig

    atomic_savefig(fig, path)  # a kill leaves the old picture or the new one
    plt.close(fig)


def _switch_of(task: str):
    """The search iteration at which a registered task's targets change, or None."""
    try:
        from mjx_mips.tasks import get_task

        return getattr(get_task(task), "switch_iteration", None)
    except ValueError:
        return None


def parse_at(text: str) -> tuple[int, ...] | None:
    """'10,25,50' -> (10, 25, 50); None, after the one-line error, if it is not that."""
    try:
        at = tuple(int(x) for x in text.split(","))
    except ValueError:
        at = ()
    if not at or min(at) < 1:
        print(f"error: --at={text!r}: must be comma-separated iteration counts >= 1", file=sys.stderr)
        return None
    return at


def known_metric(df, metric: str) -> bool:
    """Whether the runs log `metric`; if not, the one-line error naming those they do log."""
    if metric in df.columns:
        return True
    print(f"error: --metric={metric!r}: the runs have {', '.join(c for c in df.columns if df[c].dtype.kind == 'f')}", file=sys.stderr)
    return False


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--root", default="runs", help="results root that sweeps/run.py wrote (out=)")
    p.add_argument("--out", default="results/tables", help="folder for the .md tables and .png curves")
    p.add_argument("--metric", default="mean_traj_reward")
    p.add_argument("--at", default="10,25,50", help="iterations to tabulate, comma-separated")
    p.add_argument("--threshold", type=float, default=0.5, help="success-rate threshold")
    p.add_argument("--header", default="", help="text put above every table (command, card, date)")
    a = p.parse_args(argv)
    root, out = pathlib.Path(a.root), pathlib.Path(a.out)
    df = load_runs(root)
    if df.empty:
        print(f"error: no */*/seed*/metrics.jsonl under {root}", file=sys.stderr)
        return 2
    at = parse_at(a.at)
    if at is None or not known_metric(df, a.metric):
        return 2
    if not 0.0 < a.threshold <= 1.0:  # NaN fails this too
        print(f"error: --threshold={a.threshold}: a success rate in (0, 1]", file=sys.stderr)
        return 2
    interrupts.check()  # a signal recorded during a lazy import: stop before writing anything
    try:
        out.mkdir(parents=True, exist_ok=True)
        return write_tables(df, out, a, at)
    except OSError as e:
        print(f"error: cannot write into --out={out}: {e.strerror or e}", file=sys.stderr)
        return CANNOT_WRITE


def write_tables(df, out: pathlib.Path, a, at) -> int:
    """Each task's <task>.md and <task>.png in out, each renamed into place whole. Raises OSError."""
    from mjx_mips.experiment.store import atomic_write

    for task, g in sorted(df.groupby("task")):
        table = task_table(g, a.metric, at, threshold=a.threshold)
        switch = _switch_of(task)
        extra = ""
        if switch is not None:
            extra = (f"\n## After the targets change (iteration {switch})\n\nIterations counted from the first "
                     f"iteration scored with the new targets; 100% means every sample of a batch succeeds.\n\n"
                     + switch_table(g, switch))
        atomic_write(out / f"{task}.md", f"# {task}\n\n{a.header}\n\n{table}{extra}".encode())
        plot_task(task, g, out / f"{task}.png", switch=switch)
        print(f"## {task}\n{table}{extra}")
    return 0

