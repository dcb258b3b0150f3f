"""The tuning rule of results/gpu_sweep.md ("Tuned where compared") as code (`python
sweeps/choose_knob.py`): per knob and task, the value with the best mean-trajectory reward after
`count` iterations is the best; a value whose 95% Student-t CI overlaps the best's is tied with
it; the incumbent is kept if it is the best or tied, else the best is taken (`choose`). Across
tasks (`choose_across`): a value best or tied on every task is the suite's (the incumbent first,
then the best mean rank), else each task keeps its own.
"""
from __future__ import annotations

import numpy as np

from mjx_mips.analysis.learning_curves import fmt_mean_ci, reached
from mjx_mips.experiment.results import mean_ci, value_at


def values_of(labels, knob: str) -> dict[str, str]:
    """{label: value} of the labels that start with `knob` (e.g. 'pi2-h10' -> '10')."""
    return {lab: lab[len(knob):] for lab in labels if lab.startswith(knob) and len(lab) > len(knob)}


def scores(df, labels, count: int) -> dict[str, tuple[float, float]]:
    """{label: (mean, 95% CI half-width)} of the mean trajectory's reward after `count` iterations."""
    out = {}
    for label in labels:
        vals = [value_at(r, "mean_traj_reward", count) for _, r in df[df.label == label].groupby("seed")]
        if not np.all(np.isfinite(vals)):  # a diverged run must not win or lose silently
            raise ValueError(f"{label}: mean_traj_reward after {count} iterations is not finite in some seed: {vals}")
        out[label] = mean_ci(vals)
    return out


def contenders(score: dict[str, tuple[float, float]]) -> tuple[str, set[str]]:
    """(the best label, the labels tied with it, the best included): 95% CIs overlap the best's."""
    best = max(score, key=lambda k: score[k][0])
    low = score[best][0] - np.nan_to_num(score[best][1])
    return best, {k for k, (m, h) in score.items() if m + np.nan_to_num(h) >= low}


def choose(score: dict[str, tuple[float, float]], incumbent: str) -> str:
    """One task's choice: the incumbent if it is among the contenders, else the best."""
    best, tied = contenders(score)
    return incumbent if incumbent in tied else best


def choose_across(per_task: dict[str, dict[str, tuple[float, float]]], incumbent: str) -> dict[str, str]:
    """{task: value label}: one label for every task if one is a contender on all (the incumbent
    first, then the best mean rank over the tasks), else each task's own choice."""
    shared = set.intersection(*(contenders(s)[1] for s in per_task.values()))
    if incumbent in shared:
        return {task: incumbent for task in per_task}
    if shared:
        def mean_rank(label):
            return np.mean([sorted(s, key=lambda k: -s[k][0]).index(label) for s in per_task.values()])
        pick = min(sorted(shared), key=mean_rank)
        return {task: pick for task in per_task}
    return {task: choose(s, incumbent) for task, s in per_task.items()}


def _sort_key(value: str):
    try:
        return (0, float(value), value)
    except ValueError:
        return (1, 0.0, value)


def report(df, knob: str, incumbent: str, count: int) -> str:
    """Markdown: per task a table of the knob's values, then the decision."""
    inc_label = knob + incumbent
    per_task, lines = {}, []
    for task, g in df.groupby("task"):
        vals = values_of(g.label.unique(), knob)
        if not vals:
            continue
        labels = sorted(vals, key=lambda k: _sort_key(vals[k]))
        score = scores(g, labels, count)
        per_task[task] = score
        best, tied = contenders(score)
        lines += [f"### {task} (mean_traj_reward after {count} iterations decides)", "",
                  f"| value | seeds | mean_traj_reward | success_rate after {count} | iterations to success_rate >= 0.5 | status |",
                  "|---|---|---|---|---|---|"]
        for label in labels:
            runs = g[g.label == label].groupby("seed")
            succ = fmt_mean_ci(*mean_ci([value_at(r, "success_rate", count) for _, r in runs]), digits=2)
            to50 = reached(runs, "success_rate", 0.5)
            status = "best" if label == best else ("tied" if label in tied else "")
            status += " (incumbent)" if label == inc_label else ""
            lines.append(f"| {vals[label]} | {runs.ngroups} | {fmt_mean_ci(*score[label])} | {succ} | {to50} | {status} |")
        lines += ["", f"Chosen on {task} alone: {vals[choose(score, inc_label)]}.", ""]
    if not per_task:
        raise ValueError(f"--knobs {knob}=...: no label starts with {knob!r} (labels: {', '.join(sorted(df.label.unique()))})")
    if inc_label not in set.intersection(*(set(s) for s in per_task.values())):
        raise ValueError(f"--knobs {knob}={incumbent}: no run labelled {inc_label!r} on every task")
    if len(per_task) > 1:
        pick = choose_across(per_task, inc_label)
        lines.append("Across the tasks: " + ", ".join(f"{t} {values_of([l], knob)[l]}" for t, l in pick.items()) + ".")
    return "\n".join(lines) + "\n"
