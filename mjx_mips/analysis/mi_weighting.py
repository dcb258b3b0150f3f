"""Does MI weighting pay? Each method's late-switch re-success against its cost on the fixed tasks,
judged by the rules of results/mi_weighting.md (written before the runs).

    switch = late_switch(switch_df, [100, 200])     # {label: {S: Resuccess}}
    fixed  = fixed_cost(fixed_df, "reward_em")       # {label: {task: FixedCost}}
    rows   = verdicts(switch, fixed)                 # one Verdict per label
    chosen = chosen_controls(rows, CONTROL_FAMILIES) # the control value each family is compared with

Measures (as switch_timing.py and tabulate.py count them): re-success = iterations from the first
batch scored with the goal (1 = that batch) until the mean trajectory succeeds; a seed that never
does counts as the horizon + 1. Fixed-task cost: the samples' success after the last iteration,
and the iterations until the mean trajectory first succeeds (never: iterations + 1).
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from mjx_mips.analysis.learning_curves import switch_of
from mjx_mips.experiment.results import iterations_to, mean_ci
from mjx_mips.experiment.store import atomic_savefig

WITHIN = 15  # iterations after the switch
SEEDS_NEEDED = 9  # of 10
SAMPLE_SUCCESS = 0.90
SLACK = 0.05  # where the reference's samples end below SAMPLE_SUCCESS: no lower than the reference's less this
COST_RATIO = 1.5
FIXED_TASKS = ("viapoint", "reach7", "multi_viapoint", "hole_insert")
CONTROL_FAMILIES = {"reward_em with an exploration floor": "reward_em-min_std", "the mixing without MI": "mi_em_mix-const"}


class Resuccess(NamedTuple):
    """One label at one switch: iterations per seed (NaN: never within the run), the run's horizon
    after the switch, how many seeds re-succeeded within WITHIN, and the censored mean ± CI."""

    iterations: np.ndarray
    horizon: int
    within: int
    mean: tuple[float, float]

    @property
    def n(self) -> int:
        return int(self.iterations.size)


class FixedCost(NamedTuple):
    """One label on one fixed task: final sample success per seed, iterations until the mean
    succeeds per seed (censored), their means ± CI, the ratio of that mean to the reference's, and
    the sample success the target needs there (`needed_success`)."""

    success: tuple[float, float]
    iterations: tuple[float, float]
    ratio: float
    n: int
    needed: float = SAMPLE_SUCCESS

    @property
    def ok(self) -> bool:
        return self.success[0] >= self.needed and self.ratio <= COST_RATIO


def needed_success(reference_success: float | None) -> float:
    """The samples' final success a method needs on a fixed task: SAMPLE_SUCCESS, or where the
    reference's own samples end below it, the reference's less SLACK (issue 37's target; the
    earlier study's reference ended at >= 99% everywhere, where this is SAMPLE_SUCCESS)."""
    if reference_success is None or math.isnan(reference_success):
        return SAMPLE_SUCCESS
    return min(SAMPLE_SUCCESS, reference_success - SLACK)


class Verdict(NamedTuple):
    label: str
    switch_ok: bool | None  # None: a switch was not run
    fixed_ok: bool | None  # None: a fixed task was not run
    switch: dict
    fixed: dict

    @property
    def front(self) -> bool:
        return bool(self.switch_ok) and bool(self.fixed_ok)


def resuccess_at(rows, switch: int) -> dict:
    """Rows of one switch task -> {label: Resuccess}."""
    out = {}
    for label, g in sorted(rows.groupby("label")):
        its, horizons = [], []
        for _, r in sorted(g.groupby("seed")):
            n = iterations_to(r, "mean_traj_success", 1.0, switch)
            its.append(math.nan if n is None else float(n))
            horizons.append(int(r.iteration.max()) + 1 - switch)
        its = np.asarray(its)
        horizon = min(horizons)
        censored = np.where(np.isnan(its), horizon + 1.0, its)
        out[label] = Resuccess(its, horizon, int(np.sum(censored <= WITHIN)), mean_ci(censored))
    return out


def late_switch(df, switches=(100, 200)) -> dict:
    """{label: {S: Resuccess}} for the switch tasks of df whose switch is in `switches`."""
    out: dict = {}
    for task in df.task.unique():
        S = switch_of(task)
        if S in switches:
            for label, r in resuccess_at(df[df.task == task], S).items():
                out.setdefault(label, {})[S] = r
    return out


def fixed_cost(df, reference: str = "reward_em") -> dict:
    """{label: {task: FixedCost}}; the ratio is to `reference`'s mean on the same task (NaN if absent)."""
    per: dict = {}
    for (task, label), g in df.groupby(["task", "label"]):
        succ, its = [], []
        for _, r in sorted(g.groupby("seed")):
            r = r.sort_values("iteration")
            succ.append(float(r.success_rate.iloc[-1]))
            n = iterations_to(r, "mean_traj_success", 1.0)
            its.append(float(n) if n is not None else float(r.iteration.max()) + 2.0)
        per.setdefault(label, {})[task] = (mean_ci(succ), mean_ci(its), len(succ))
    out: dict = {}
    for label, tasks in per.items():
        for task, (succ, its, n) in tasks.items():
            ref = per.get(reference, {}).get(task)
            ratio = its[0] / ref[1][0] if ref is not None and ref[1][0] > 0 else math.nan
            needed = needed_success(None if ref is None else ref[0][0])
            out.setdefault(label, {})[task] = FixedCost(succ, its, ratio, n, needed)
    return out


def _all_known(oks: list[bool], complete: bool) -> bool | None:
    """False as soon as one part fails; True only if every part was run and passes; else None."""
    if not all(oks):
        return False
    return True if complete else None


def verdicts(switch: dict, fixed: dict, switches=(100, 200), tasks=FIXED_TASKS,
             families: dict = CONTROL_FAMILIES) -> list[Verdict]:
    """One Verdict per label with a late-switch run, and per value of a control family with any
    run (the rules show every value): the target of results/mi_weighting.md, part by part. A part
    is no as soon as one of its runs fails it, None ("not run") where what was run passes but
    some of it was not run."""
    tasks = list(tasks)
    labels = set(switch) | {label for label in fixed if label.startswith(tuple(families.values()))}
    out = []
    for label in sorted(labels):
        s, f = switch.get(label, {}), fixed.get(label, {})
        switch_ok = _all_known([s[S].within >= SEEDS_NEEDED * s[S].n / 10 for S in switches if S in s],
                               all(S in s for S in switches))
        fixed_ok = _all_known([f[t].ok for t in tasks if t in f],
                              all(t in f for t in tasks))
        out.append(Verdict(label, switch_ok, fixed_ok, s, f))
    return out


def chosen_controls(rows: list[Verdict], families: dict = CONTROL_FAMILIES, switches=(100, 200)) -> dict:
    """{family: (label, meets the fixed tasks)}: among the family's values that meet the fixed-task
    conditions, the most seeds re-succeeding within WITHIN at the switches together, ties by the
    fewer mean iterations (summed); if none meets them, the most re-successes alone."""
    out = {}
    for family, prefix in families.items():
        # values run at every switch; failing that (values that fail the fixed tasks need not run
        # at both), those run at any, compared over the switches each was run at
        members = ([r for r in rows if r.label.startswith(prefix) and all(S in r.switch for S in switches)]
                   or [r for r in rows if r.label.startswith(prefix) and r.switch])
        if not members:
            continue
        ok = [r for r in members if r.fixed_ok]
        pool = ok or members
        key = lambda r: (-sum(x.within for x in r.switch.values()), sum(x.mean[0] for x in r.switch.values()))  # noqa: E731
        best = min(pool, key=key)
        out[family] = (best.label, bool(ok))
    return out


# ---- the report ---------------------------------------------------------------------------------
def _ci(m: tuple[float, float], digits: int = 3) -> str:
    mean, half = m
    return f"{mean:.{digits}g}" if math.isnan(half) else f"{mean:.{digits}g} ± {half:.2g}"


def _yes(ok: bool | None) -> str:
    return "not run" if ok is None else ("**yes**" if ok else "no")


def answer_table(rows: list[Verdict], chosen: dict, switches=(100, 200), tasks=None, k: int | None = None,
                 head_line: bool = True) -> str:
    """The table a reader takes in at a glance: per label, the re-success within WITHIN iterations
    at each late switch, the worst fixed-task sample success and cost ratio, and both verdicts."""
    tasks = sorted({t for r in rows for t in r.fixed}) if tasks is None else list(tasks)
    picked = {label: family for family, (label, _) in chosen.items()}
    head = ((["K"] if k is not None else []) + ["method"] + [f"S = {S}: seeds within {WITHIN} (iterations)" for S in switches]
            + ["fixed tasks: lowest final sample success", "highest cost (mean iterations to success / reward_em's)",
               "late switch target", "fixed-task target", "both"])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)] if head_line else []
    for r in rows:
        name = r.label + (f" (the control: {picked[r.label]})" if r.label in picked else "")
        cells = ([str(k)] if k is not None else []) + [name]
        for S in switches:
            s = r.switch.get(S)
            cells.append("-" if s is None else f"{s.within}/{s.n} ({_ci(s.mean)})")
        f = [r.fixed[t] for t in tasks if t in r.fixed]
        if f:
            low = min(range(len(f)), key=lambda i: f[i].success[0])
            high = max(range(len(f)), key=lambda i: f[i].ratio)
            low_task = [t for t in tasks if t in r.fixed][low]
            high_task = [t for t in tasks if t in r.fixed][high]
            cells += [f"{f[low].success[0]:.0%} ({low_task})", f"{f[high].ratio:.2f} ({high_task})"]
        else:
            cells += ["-", "-"]
        cells += [_yes(r.switch_ok), _yes(r.fixed_ok), "**yes**" if r.front else "no"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def glance_table(rows: list[Verdict], chosen: dict, switches=(100, 200), tasks=FIXED_TASKS, order=None, k: int | None = None,
                 head_line: bool = True) -> str:
    """results/mi_weighting_answer.md's table: per label, seeds re-succeeding within WITHIN (mean iterations)
    at each switch, then per fixed task the samples' final success / the mean's iterations to
    success (ratio to the reference), a failing number in bold, and the verdict in words.
    order: labels first, in this order (the rest after, sorted)."""
    picked = {label: family for family, (label, _) in chosen.items()}
    ranked = sorted(rows, key=lambda r: (order.index(r.label) if order and r.label in order else len(order or ()), r.label))
    head = ((["K"] if k is not None else []) + ["method"] + [f"switch at {S}: seeds within {WITHIN} (iterations)" for S in switches]
            + [f"{t}: samples' success / mean succeeds after" for t in tasks] + ["target"])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)] if head_line else []
    for r in ranked:
        cells = ([str(k)] if k is not None else []) + [r.label + (f" ({picked[r.label]}: the control compared)" if r.label in picked else "")]
        for S in switches:
            x = r.switch.get(S)
            cells.append("-" if x is None else (f"{x.within}/{x.n}" if x.within >= SEEDS_NEEDED * x.n / 10 else f"**{x.within}/{x.n}**")
                         + f" ({_ci(x.mean, 3)})")
        for t in tasks:
            c = r.fixed.get(t)
            if c is None:
                cells.append("-")
                continue
            succ = f"{c.success[0]:.0%}" if c.success[0] >= c.needed else f"**{c.success[0]:.0%}**"
            its = f"{c.iterations[0]:.3g}" + (f" ({c.ratio:.2f}x)" if c.ratio <= COST_RATIO else f" (**{c.ratio:.2f}x**)")
            cells.append(f"{succ} / {its}")
        failed = [w for w, ok in (("the switch", r.switch_ok), ("the fixed tasks", r.fixed_ok)) if ok is False]
        untested = [w for w, ok in (("the switch", r.switch_ok), ("the fixed tasks", r.fixed_ok)) if ok is None]
        cells.append("**yes**" if r.front else ("no: " + " and ".join(failed) if failed else "not judged: " + " and ".join(untested) + " not all run"))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def fixed_table(fixed: dict, tasks=None) -> str:
    """Per label and fixed task: final sample success and iterations until the mean succeeds (mean ± CI)."""
    tasks = sorted({t for v in fixed.values() for t in v}) if tasks is None else list(tasks)
    head = ["method"] + [f"{t}: samples' success at the end / mean succeeds after (ratio)" for t in tasks]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for label in sorted(fixed):
        cells = [label]
        for t in tasks:
            c = fixed[label].get(t)
            cells.append("-" if c is None else f"{_ci(c.success, 2)} / {_ci(c.iterations)} ({c.ratio:.2f})")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def separated(a: FixedCost, b: FixedCost) -> list[str]:
    """What separates two labels on one fixed task: "iterations" and/or "success" where their 95%
    intervals over seeds (mean ± half-width) do not overlap; [] where neither does."""
    def apart(x, y):
        return abs(x[0] - y[0]) > (0.0 if math.isnan(x[1]) else x[1]) + (0.0 if math.isnan(y[1]) else y[1])

    return [w for w, x, y in (("iterations", a.iterations, b.iterations), ("success", a.success, b.success)) if apart(x, y)]


def separation_table(fixed: dict, reference: str, tasks) -> str:
    """Per fixed task: the labels it separates from the reference (`separated`), with the numbers."""
    lines = ["| task | separated from " + reference + " | not separated |", "|---|---|---|"]
    for t in tasks:
        ref = fixed.get(reference, {}).get(t)
        if ref is None:
            lines.append(f"| {t} | not run | - |")
            continue
        apart, together = [], []
        for label in sorted(fixed):
            c = fixed[label].get(t)
            if label == reference or c is None:
                continue
            how = separated(c, ref)
            (apart if how else together).append(
                f"{label} ({' and '.join(how) + ': ' if how else ''}{_ci(c.iterations)} iterations, {_ci(c.success, 2)} success)")
        ref_cell = f" (the reference: {_ci(ref.iterations)} iterations, {_ci(ref.success, 2)} success)"
        lines.append(f"| {t}{ref_cell} | {'; '.join(apart) or 'none'} | {'; '.join(together) or 'none'} |")
    return "\n".join(lines)


def conclusion(rows: list[Verdict], chosen: dict) -> str:
    """One paragraph, from the verdicts alone: which methods reach the target, and what the controls do."""
    mi = [r for r in rows if r.label.startswith("mi_em") and not r.label.startswith("mi_em_mix-const")]
    reached = [r.label for r in mi if r.front]
    controls = [r for r in rows if any(r.label.startswith(p) for p in CONTROL_FAMILIES.values())]
    controls_reached = [r.label for r in controls if r.front]
    parts = []
    if reached and not controls_reached:
        parts.append(f"**The MI weighting pays**: {', '.join(reached)} reach{'es' if len(reached) == 1 else ''} the target "
                     "and no control value does.")
    elif reached:
        parts.append(f"{', '.join(reached)} reach the target, but so do the controls {', '.join(controls_reached)}: "
                     "the MI weighting is not what does it.")
    else:
        parts.append("**No MI method reaches the target.**")
    for family, (label, ok) in chosen.items():
        r = next(x for x in rows if x.label == label)
        parts.append(f"The control '{family}' compared is {label}" + ("" if ok else " (no value of it meets the fixed-task conditions)")
                     + f": late switch target {_yes(r.switch_ok).strip('*')}, fixed-task target {_yes(r.fixed_ok).strip('*')}.")
    return " ".join(parts)


def front_plot(rows: list[Verdict], path, switches=(100, 200)) -> None:
    """Each label as a point: x = its highest fixed-task cost ratio, y = its lowest late-switch
    re-success share; the target region shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 5.5))
    ax.axvspan(0, COST_RATIO, ymin=0, ymax=1, color="0.93")
    ax.axhspan(SEEDS_NEEDED / 10, 1.05, color="0.85")
    shown = 0
    for r in rows:
        if not r.fixed or any(S not in r.switch for S in switches):
            continue
        shown += 1
        x = max(c.ratio for c in r.fixed.values())
        y = min(r.switch[S].within / r.switch[S].n for S in switches)
        low = min(c.success[0] for c in r.fixed.values())
        ax.scatter([x], [y], s=40 + 160 * low, marker="*" if r.front else "o", zorder=3)
        # labels staggered: points of equal cost and share (the reference and its floor) overlap
        ax.annotate(f"{r.label} ({low:.0%})", (x, y), textcoords="offset points", xytext=(5, 4 + 11 * (shown % 3)), fontsize=7)
    ax.set_xlabel("highest cost on the fixed tasks: mean iterations until the mean succeeds / reward_em's")
    ax.set_ylabel(f"lowest share of seeds re-succeeding within {WITHIN} iterations (S = {', '.join(map(str, switches))})")
    ax.set_title("the target: the dark band (late switch) left of 1.5 (fixed-task cost); marker size and (%): the lowest "
                 "final sample success", fontsize=8)
    ax.set_ylim(-0.05, 1.05)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    atomic_savefig(fig, path)  # a kill leaves the old picture or the new one
    plt.close(fig)


# ---- what a self-update keeps ------------------------------------------------------------------
def end_std(promp) -> float:
    """The spread of the trajectory distribution at the last record: the root of the trace of its
    covariance there (Sigma_y left out), in the joints' units."""
    from mjx_mips.promp import trajectory_covariance

    return float(np.sqrt(np.trace(np.asarray(trajectory_covariance(promp, include_noise=False)[0][-1], np.float64))))


def self_update_kept(method, state) -> float:
    """The share of the end point's spread an update of `method` (mi_em_cond or mi_em_mix) keeps
    when the fit it moves towards is the current distribution itself (nothing to move towards),
    with the relevance the state remembers: 1 for an update that keeps what it does not move
    (blend_step.py's measurement; mi_em_blend's projection kept 0.977-0.984)."""
    import jax.numpy as jnp

    from mjx_mips import weighting
    from mjx_mips.methods import relevance_of_memory
    from mjx_mips.promp import keep_conditional, mix_per_weight

    p = state.promp
    e_t = relevance_of_memory(method.params, state.inner)
    if method.name == "mi_em_cond":
        new, _ = keep_conditional(p, p, e_t >= method.params.threshold, method.params.tol)
    elif method.name == "mi_em_mix":
        if method.params.relevance == "constant":
            e_w = jnp.full(p.mu_w.shape, method.params.e_const, p.mu_w.dtype)
        else:
            e_w = weighting.weight_relevance(e_t, p.phi, p.n_dims, method.params.per_weight)
        new = mix_per_weight(p, p, e_w)
    else:
        raise ValueError(f"method {method.name!r}: the self-update is defined for mi_em_cond and mi_em_mix")
    return end_std(new) / end_std(p)


def switch_self_updates(root, task_name: str, label: str) -> np.ndarray | None:
    """self_update_kept of each seed's distribution at the switch (the run's kept checkpoint
    it<S>.npz), for the runs <root>/<task>/<label>/seed*. None if a seed kept no such checkpoint."""
    from mjx_mips.experiment.packed import locate
    from mjx_mips.experiment.store import (KEPT_CHECKPOINTS, SEED_FOLDER, experiment_of, kept_checkpoint_name, read_checkpoint,
                                           read_run, restore_state)
    from mjx_mips.experiment.train import method_of
    from mjx_mips.tasks import get_task

    root = locate(root)  # a folder, or a packed root (experiment/packed.py)
    S = switch_of(task_name)
    out = []
    for folder in sorted(f for f in (root / task_name / label).glob("seed*") if f.is_dir() and SEED_FOLDER.match(f.name)):
        path = folder / KEPT_CHECKPOINTS / kept_checkpoint_name(S)
        if not path.exists():
            return None
        exp = experiment_of(read_run(folder))  # checked whole (its final checkpoint may be dropped)
        task = get_task(exp.run.task)
        method = method_of(exp, task)
        state = restore_state(read_checkpoint(path), method.init(task.init_promp()), path)
        out.append(self_update_kept(method, state))
    return np.asarray(out) if out else None
