"""Does the batch size change who wins? Rankings of two results roots side by side, e.g. the CPU
sweep at K = 256 and the GPU sweep at K = 4096 (`python sweeps/compare_k.py`; results/k_ranking.md).

`scores` are each label's mean ± 95% CI of a metric after `count` iterations; `ranks` orders them;
`ties_with_best` names the best and those whose CI overlaps it; `ranking_tables` and
`mi_noise_table` are the Markdown of the page.
"""
from __future__ import annotations

import math

import numpy as np

from mjx_mips.analysis.learning_curves import fmt_mean_ci
from mjx_mips.experiment.results import mean_ci, value_at
from mjx_mips.mi import auto_n_bins


def scores(df, metric: str, count: int) -> dict[str, tuple[float, float, int]]:
    """One task's runs -> {label: (mean, 95% CI half-width, n seeds)} of the metric after `count` iterations."""
    out = {}
    for label, g in df.groupby("label"):
        vals = [value_at(r, metric, count) for _, r in g.groupby("seed")]
        out[label] = (*mean_ci(vals), len(vals))
    return out


def ranks(score: dict[str, tuple[float, float, int]]) -> dict[str, int]:
    """{label: rank}, 1 = the highest mean (rewards are maximised)."""
    order = sorted(score, key=lambda k: -score[k][0])
    return {label: i + 1 for i, label in enumerate(order)}


def ties_with_best(score: dict[str, tuple[float, float, int]]) -> tuple[str, list[str]]:
    """The label of the highest mean and the other labels whose 95% CI overlaps its CI."""
    best = max(score, key=lambda k: score[k][0])
    low = score[best][0] - np.nan_to_num(score[best][1])
    tied = [k for k in sorted(score) if k != best and score[k][0] + np.nan_to_num(score[k][1]) >= low]
    return best, tied


def _best_and_ties(score) -> str:
    best, tied = ties_with_best(score)
    return best + (f" ({', '.join(tied)})" if tied else "")


def _shared_tasks(frames: list) -> list[str]:
    return sorted(set.intersection(*(set(f.task.unique()) for f in frames)))


def batch_of(df) -> int:
    """The batch size K of a root's runs (their `batch` setting; -1 where it is not logged)."""
    return int(df["batch"].iloc[0]) if "batch" in df.columns else -1


def ranking_tables(frames: list, names: list[str], metric: str, at: tuple[int, ...]) -> str:
    """Markdown: per task shared by the roots, one row per method, a column per (root, iteration)."""
    lines = []
    for task in _shared_tasks(frames):
        groups = [df[df.task == task] for df in frames]
        labels = sorted(set.intersection(*(set(g.label.unique()) for g in groups)))  # ranked among these only
        cols = []  # (header, {label: (mean, half, n)}, {label: rank})
        for g, name in zip(groups, names):
            g = g[g.label.isin(labels)]
            n_iter = int(g.iteration.max()) + 1
            for count in sorted({c for c in at if c <= n_iter} | {n_iter}):
                sc = scores(g, metric, count)
                cols.append((f"{name} @ it {count}", sc, ranks(sc)))
        lines += [f"## {task}", "", f"{metric}, mean ± 95% CI over seeds (rank among these methods). "
                  "Best per column, with the methods whose CI overlaps the best's in brackets: "
                  + "; ".join(f"{head}: {_best_and_ties(sc)}" for head, sc, _ in cols) + ".", "",
                  "| method | " + " | ".join(head for head, _, _ in cols) + " |", "|---|" + "---|" * len(cols)]
        for label in labels:
            cells = [f"{fmt_mean_ci(*sc[label][:2])} ({rk[label]})" for _, sc, rk in cols]
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def mi_noise_table(frames: list, names: list[str], label: str = "mi_em") -> str:
    """Markdown: spread over seeds of the MI profile's max and mean at iteration 0 (the prior), per task and root."""
    head = "| task | root | K | n_bins | seeds | mi_max mean | mi_max sd | mi_mean mean | mi_mean sd | sd / mean (mi_mean) |"
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for task in _shared_tasks(frames):
        for df, name in zip(frames, names):
            g = df[(df.task == task) & (df.label == label) & (df.iteration == 0)]
            if g.empty or "mi_mean" not in g.columns:
                continue
            bins = g["mi.n_bins"].iloc[0] if "mi.n_bins" in g.columns else "auto"
            bins = auto_n_bins(batch_of(g)) if bins == "auto" else bins
            mx, mn = g.mi_max.to_numpy(np.float64), g.mi_mean.to_numpy(np.float64)
            sd = lambda x: float(x.std(ddof=1)) if x.size > 1 else math.nan
            lines.append(f"| {task} | {name} | {batch_of(g)} | {bins} | {len(g)} | {mx.mean():.3g} | {sd(mx):.2g} | "
                         f"{mn.mean():.3g} | {sd(mn):.2g} | {sd(mn) / mn.mean():.2g} |")
    return "\n".join(lines) + "\n"
