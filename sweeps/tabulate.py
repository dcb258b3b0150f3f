"""Learning-curve tables and plots over seeds, from the run folders that sweeps/run.py writes.

    python sweeps/tabulate.py --root runs --out results/tables

For each task: a Markdown table of methods with the mean and 95% confidence interval over seeds
(Student t) of the reward at fixed iterations, the final success rate, and the iterations each
seed needed to reach a success-rate threshold; and a PNG of learning curves with CI bands.
"""
from __future__ import annotations

import argparse
import json
import math
import pathlib
import sys
from collections import defaultdict

import numpy as np


def load_runs(root: pathlib.Path) -> dict:
    """{task: {label: {seed: [metric rows]}}} of every run folder with a metrics.jsonl under root."""
    runs: dict = defaultdict(lambda: defaultdict(dict))
    for metrics in sorted(root.glob("*/*/seed*/metrics.jsonl")):
        seed_dir = metrics.parent
        rows = [json.loads(line) for line in metrics.read_text().splitlines() if line.strip()]
        if rows:
            runs[seed_dir.parent.parent.name][seed_dir.parent.name][int(seed_dir.name[4:])] = rows
    return runs


def mean_ci(values) -> tuple[float, float]:
    """Mean and half-width of the 95% Student-t confidence interval. n = 1 gives a NaN width."""
    from scipy import stats  # SciPy comes with JAX; its t quantiles are exact

    x = np.asarray(values, dtype=np.float64)
    n = x.size
    if n < 2:
        return float(x.mean()), math.nan
    half = stats.t.ppf(0.975, n - 1) * x.std(ddof=1) / math.sqrt(n)
    return float(x.mean()), float(half)


def value_at(rows: list[dict], metric: str, iteration: int) -> float:
    """The metric at a 1-based iteration count (the last row if the run is shorter)."""
    return rows[min(iteration, len(rows)) - 1][metric]


def iterations_to(rows: list[dict], metric: str, threshold: float) -> int | None:
    """First 1-based iteration at which metric >= threshold, or None if never."""
    for r in rows:
        if r[metric] >= threshold:
            return r["iteration"] + 1
    return None


def _fmt(mean: float, half: float, digits: int = 3) -> str:
    if math.isnan(half):
        return f"{mean:.{digits}g}"
    return f"{mean:.{digits}g} ± {half:.2g}"


def task_table(
    by_label: dict,
    metric: str = "mean_traj_reward",
    at: tuple[int, ...] = (10, 25, 50),
    success_metric: str = "success_rate",
    threshold: float = 0.5,
) -> str:
    """Markdown table of one task: rows are methods (labels), cells mean ± 95% CI over seeds."""
    n_iter = max(len(rows) for seeds in by_label.values() for rows in seeds.values())
    cols = [c for c in at if c < n_iter] + [n_iter]
    head = (
        ["method", "seeds"]
        + [f"{metric} @ it {c}" for c in cols]
        + [f"final {success_metric}", f"iterations to {success_metric} >= {threshold:g}"]
    )
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for label in sorted(by_label):
        seeds = by_label[label]
        runs = [seeds[s] for s in sorted(seeds)]
        cells = [label, str(len(runs))]
        cells += [_fmt(*mean_ci([value_at(r, metric, c) for r in runs])) for c in cols]
        cells.append(_fmt(*mean_ci([r[-1][success_metric] for r in runs]), digits=2))
        reached = [i for i in (iterations_to(r, success_metric, threshold) for r in runs) if i is not None]
        cells.append(f"{_fmt(*mean_ci(reached))} ({len(reached)}/{len(runs)} seeds)" if reached else f"never (0/{len(runs)})")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plot_task(task: str, by_label: dict, path: pathlib.Path, metrics=("mean_reward", "mean_traj_reward", "success_rate")):
    """Learning curves (mean and 95% CI band over seeds) against rollouts used, one panel a metric."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(metrics), figsize=(5 * len(metrics), 3.6))
    for ax, metric in zip(np.atleast_1d(axes), metrics):
        for label in sorted(by_label):
            runs = list(by_label[label].values())
            n = min(len(r) for r in runs)
            Y = np.array([[row[metric] for row in r[:n]] for r in runs])
            x = np.array([row["rollouts"] for row in runs[0][:n]])
            stats = [mean_ci(Y[:, i]) for i in range(n)]
            m = np.array([s[0] for s in stats])
            h = np.nan_to_num(np.array([s[1] for s in stats]))
            ax.plot(x, m, label=f"{label} ({len(runs)})")
            ax.fill_between(x, m - h, m + h, alpha=0.2)
        ax.set_xlabel("rollouts")
        ax.set_title(metric)
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].legend(fontsize=8)
    fig.suptitle(f"{task}: mean and 95% CI over seeds")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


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
    runs = load_runs(root)
    if not runs:
        print(f"error: no */*/seed*/metrics.jsonl under {root}", file=sys.stderr)
        return 2
    try:
        at = tuple(int(x) for x in a.at.split(","))
    except ValueError:
        print(f"error: --at={a.at!r}: must be comma-separated integers", file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    for task, by_label in sorted(runs.items()):
        table = task_table(by_label, a.metric, at, threshold=a.threshold)
        (out / f"{task}.md").write_text(f"# {task}\n\n{a.header}\n\n{table}")
        plot_task(task, by_label, out / f"{task}.png")
        print(f"## {task}\n{table}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
