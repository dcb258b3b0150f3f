"""Does the batch size change who wins? Two results roots side by side, e.g. the CPU sweep at
K = 256 and the GPU sweep at K = 4096.

    python sweeps/compare_k.py --roots results/cpu_runs results/gpu_runs --at 40 --out results/k_ranking.md

Per task and method: the mean trajectory's reward (mean ± 95% CI over seeds) and its rank among
the methods, at each root's iterations in --at (and each root's last), and which methods tie with
the best (95% CIs overlapping). Then the noise of the MI profile at iteration 0, where every seed samples
the same prior, so that the spread over seeds of the profile's summaries is the estimator's and
the sampling's alone.

Prints the Markdown and, with --out, writes it there too (renamed into place whole). Exit status:
0 done, 2 bad input (an option, a root without runs), 6 --out cannot be written, 130 interrupted
(Ctrl-C or SIGTERM, at any instant: one line).
"""
from __future__ import annotations

from mjx_mips.experiment import interrupts  # the standard library only


import argparse
import math
import sys

import numpy as np

from mjx_mips.experiment.results import load_runs, mean_ci, value_at
from mjx_mips.mi import auto_n_bins
from mjx_mips.commands.common import CANNOT_WRITE, Refused, fail
from mjx_mips.commands.tabulate import fmt_mean_ci, known_metric, parse_at, print_and_write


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


def _batch(df) -> int:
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
            bins = auto_n_bins(_batch(g)) if bins == "auto" else bins
            mx, mn = g.mi_max.to_numpy(np.float64), g.mi_mean.to_numpy(np.float64)
            sd = lambda x: float(x.std(ddof=1)) if x.size > 1 else math.nan
            lines.append(f"| {task} | {name} | {_batch(g)} | {bins} | {len(g)} | {mx.mean():.3g} | {sd(mx):.2g} | "
                         f"{mn.mean():.3g} | {sd(mn):.2g} | {sd(mn) / mn.mean():.2g} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--roots", nargs="+", required=True, help="results roots that sweeps/run.py wrote (out=)")
    p.add_argument("--names", nargs="*", help="a short name per root (default: K=<batch>)")
    p.add_argument("--metric", default="mean_traj_reward")
    p.add_argument("--at", default="40", help="iteration counts to compare, comma-separated (each root's last is added)")
    p.add_argument("--out", help="write the Markdown here as well")
    p.add_argument("--header", default="", help="text put above the tables (commands, cards, dates)")
    a = p.parse_args(argv)
    frames = [load_runs(r) for r in a.roots]
    for root, df in zip(a.roots, frames):
        if df.empty:
            print(f"error: --roots {root}: no */*/seed*/metrics.jsonl under it", file=sys.stderr)
            return 2
    if a.names and len(a.names) != len(a.roots):
        print(f"error: --names has {len(a.names)} names for {len(a.roots)} roots", file=sys.stderr)
        return 2
    at = parse_at(a.at)
    if at is None or not all(known_metric(df, a.metric) for df in frames):
        return 2
    names = a.names or [f"K={_batch(df)}" for df in frames]
    text = (f"# Does K change the ranking?\n\n{a.header}\n\n" + ranking_tables(frames, names, a.metric, at)
            + "\n## Noise of the MI profile at iteration 0 (mi_em; every seed samples the same prior)\n\n"
            + "n_bins is the automatic choice for K, so the MI values of different K are on different scales "
              "(at most log n_bins); the relative spread is comparable.\n\n" + mi_noise_table(frames, names))
    interrupts.check()  # a signal recorded during a lazy import: stop before writing anything
    try:
        print_and_write(text, a.out)
    except OSError as e:
        return fail(Refused(f"cannot write --out={a.out}: {e.strerror or e}", CANNOT_WRITE))
    return 0

