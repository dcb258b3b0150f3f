"""Learning curves over seeds: the tables and plots of `python sweeps/tabulate.py`, from the
DataFrame of `mjx_mips.experiment.results.load_runs` (one row per run and iteration).

    task_table(df)            one task's methods: the mean trajectory's reward at fixed iterations,
                              the final success rate, iterations to a success threshold (mean ± 95% CI)
    switch_table(df, S)       a task whose targets change at iteration S: iterations to succeed again
    plot_task(task, df, path) learning curves with 95% CI bands against rollouts used
    reached(runs, ...)        one cell: iterations each seed needed to reach a threshold
    switch_of(task)           the iteration at which a registered task's targets change, or None
"""
from __future__ import annotations

import math
import pathlib

import numpy as np

from mjx_mips.experiment.results import iterations_to, mean_ci, value_at


def fmt_mean_ci(mean: float, half: float, digits: int = 3) -> str:
    """'mean ± half' (half to 2 digits); the mean alone where there is no interval (one seed)."""
    if math.isnan(half):
        return f"{mean:.{digits}g}"
    return f"{mean:.{digits}g} ± {half:.2g}"


def reached(runs, metric: str, threshold: float, after: int = 0) -> str:
    """One cell over seeds (runs: [(seed, rows)]): the mean ± 95% CI of the iterations each seed
    needed for `metric` to reach `threshold` after iteration `after`, and how many seeds did."""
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
        cells.append(reached(runs, success, threshold))
        if with_mean:
            cells.append(reached(runs, mean_success, 1.0))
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
        mean_after = reached(runs, mean_success, 1.0, switch) if mean_success in g.columns else "-"
        lines.append("| " + " | ".join([label, str(len(runs)), fmt_mean_ci(*mean_ci(before), digits=2), fmt_mean_ci(*mean_ci(at), digits=2),
                                        reached(runs, success, 0.5, switch), reached(runs, success, 1.0, switch),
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


def switch_of(task: str):
    """The search iteration at which a registered task's targets change, or None
    (`mjx_mips.tasks.switch_iteration`)."""
    from mjx_mips.tasks import switch_iteration

    return switch_iteration(task)
