"""Does MI weighting pay? The answer table of results/mi_weighting.md's study, from its runs.

    python sweeps/mi_answer.py --switch-root results/mi_switch_runs --fixed-root results/mi_fixed_runs \\
        --out results/mi_answer --header "..."

Reads the runs with load_runs (switch tasks with S = 100 and 200; the fixed tasks; several roots
each, e.g. earlier runs of the same configurations, which must not overlap), applies the
rules written before the runs (mjx_mips/analysis/mi_weighting.py holds them as code) and writes
<out>.md (the verdict per method, the control each family is compared with, the fixed-task
table) and <out>.png (every method's late-switch re-success against its fixed-task cost), each
renamed into place whole. Exit status: 0 written, 2 bad input (an option, a root without runs,
a run in two roots, a reference not among the fixed runs), 6 --out cannot be written, 130
interrupted (Ctrl-C or SIGTERM, at any instant: one line).
"""
from __future__ import annotations

import pathlib

from mjx_mips.commands.common import Parser, Refused, cannot_write, check_prefix_out, in_path, one_line_refusals, out_path
from mjx_mips.experiment import interrupts

# the methods first, then each control family by value
GLANCE_ORDER = ["mi_em_cond", "mi_em_cond-threshold0.25", "mi_em_mix-max", "mi_em_mix", "reward_em", "reward_em-min_std0.03",
                "reward_em-min_std0.1", "reward_em-min_std0.3", "mi_em_mix-const0.75", "mi_em_mix-const0.5",
                "mi_em_mix-const0.25", "pi2", "mi_em_blend"]


def _names(text: str) -> tuple[str, ...]:
    """--fixed-tasks: registered task names, comma-separated."""
    from mjx_mips.tasks import task_names

    names = tuple(n for n in text.split(",") if n)
    unknown = [n for n in names if n not in task_names()]
    if not names or unknown:
        raise Refused(f"--fixed-tasks={text!r}: comma-separated task names, of {', '.join(task_names())}")
    return names


def _switches(text: str) -> tuple[int, ...]:
    """--switches: positive iterations, comma-separated."""
    try:
        values = tuple(int(v) for v in text.split(",") if v)
    except ValueError:
        values = ()
    if not values or min(values) < 1:
        raise Refused(f"--switches={text!r}: comma-separated positive iterations, e.g. 100,200")
    return values


@one_line_refusals
def main(argv=None) -> int:
    import pandas as pd

    from mjx_mips.analysis import mi_weighting as mw
    from mjx_mips.experiment.results import finished_only, load_runs, mean_ci
    from mjx_mips.experiment.packed import locate
    from mjx_mips.experiment.store import atomic_write

    interrupts.check()  # a signal recorded during these imports: stop before any work (it went on to the end)
    p = Parser(description=__doc__.splitlines()[0])
    p.add_argument("--switch-root", type=in_path, required=True, nargs="+", help="runs of the switch tasks (viapoint_switch100 and 200, ...)")
    p.add_argument("--fixed-root", type=in_path, required=True, nargs="+", help="runs of the fixed tasks")
    p.add_argument("--reference", default="reward_em")
    p.add_argument("--rules", type=in_path, default="results/mi_weighting.md", help="the page whose rules, written before the runs, are applied")
    p.add_argument("--out", type=out_path, default="results/mi_answer", help="writes <out>.md and <out>.png")
    p.add_argument("--header", default="", help="text put above the tables (commands, machine, date)")
    p.add_argument("--fixed-tasks", type=_names, default=",".join(mw.FIXED_TASKS),
                   help="comma-separated fixed tasks the target counts (default: the capsule arms' four)")
    p.add_argument("--switches", type=_switches, default="100,200", help="comma-separated switch iterations the target counts")
    p.add_argument("--separation", action="store_true",
                   help="also tabulate, per fixed task, the methods whose 95%% intervals over seeds do not overlap the reference's")
    a = p.parse_args(argv)
    out = check_prefix_out(a.out)  # said before the runs are read
    frames = {}
    for flag, roots in (("--switch-root", a.switch_root), ("--fixed-root", a.fixed_root)):
        dfs = []
        for root in map(pathlib.Path, roots):
            if not locate(root).is_dir():  # a folder, or a packed root
                raise Refused(f"{flag}={root}: not a folder of runs")
            df = load_runs(root)
            if df.empty:
                raise Refused(f"{flag}={root}: no runs under it")
            dfs.append(df)
        df = finished_only(pd.concat(dfs, ignore_index=True))
        # the same run twice; the same task, label and seed at two K are two runs (each K is judged alone)
        twice = df[df.duplicated(["task", "label", "seed", "batch", "iteration"])]
        if not twice.empty:
            r = twice.iloc[0]
            raise Refused(f"{flag}: {r.task}/{r.label}/seed{r.seed} at K = {r.batch} is in two of the roots {', '.join(roots)}")
        frames[flag] = df
    switch_df, fixed_df = frames["--switch-root"], frames["--fixed-root"]
    # a root may hold other tasks' runs too: each side keeps its own kind, and refuses where none is left
    switch_df = switch_df[switch_df.task.isin([t for t in switch_df.task.unique() if mw.switch_of(t) is not None])]
    fixed_df = fixed_df[fixed_df.task.isin(a.fixed_tasks)]
    if switch_df.empty:
        raise Refused(f"--switch-root: no finished run of a task with a switch under {', '.join(a.switch_root)}")
    if fixed_df.empty:
        raise Refused(f"--fixed-root: no finished run of the fixed tasks ({', '.join(a.fixed_tasks)}) "
                      f"under {', '.join(a.fixed_root)}")
    ks = sorted({int(k) for k in switch_df.batch.unique()} | {int(k) for k in fixed_df.batch.unique()})
    per_k = {}  # K -> (rows, chosen, fixed cost): each batch size judged on its own, against the reference at that K
    for K in ks:
        fixed_k = fixed_df[fixed_df.batch == K]
        if a.reference not in set(fixed_k.label):
            raise Refused(f"--reference={a.reference!r}: the fixed runs at K = {K} have "
                          f"{', '.join(sorted(set(fixed_k.label))) or 'none'}")
        cost = mw.fixed_cost(fixed_k, a.reference)
        rows = mw.verdicts(mw.late_switch(switch_df[switch_df.batch == K], a.switches), cost, a.switches, a.fixed_tasks)
        per_k[K] = (rows, mw.chosen_controls(rows, switches=a.switches), cost)
    kept = []  # what a self-update keeps of the end point's spread at the switch (blend_step.py's measurement)
    for root in a.switch_root:
        for task in sorted(switch_df.task.unique()):
            for label in sorted(switch_df[switch_df.task == task].label.unique()):
                if label.startswith(("mi_em_cond", "mi_em_mix")) and (locate(root) / task / label).is_dir():
                    v = mw.switch_self_updates(root, task, label)
                    if v is not None:
                        where = f" {root} |" if len(ks) > 1 else ""  # each K's runs are a root of their own
                        kept.append(f"| {task} | {label} |{where} {mw._ci(mean_ci(v), 4)} | {v.min():.4f} |")
    kept_md = ("" if not kept else "\n## The update with itself at the switch\n\nThe distribution at the switch (each seed's kept "
               "checkpoint) updated towards itself with the relevance it remembers: the share of the end point's spread "
               "kept (root of the trace of the covariance at the last record; mi_em_blend's projection kept 0.977-0.984, "
               "results/blend_step.md).\n\n" + ("| task | method | runs | kept (mean ± 95% CI over seeds) | lowest seed |\n|---|---|---|---|---|\n"
               if len(ks) > 1 else "| task | method | kept (mean ± 95% CI over seeds) | lowest seed |\n|---|---|---|---|\n")
               + "\n".join(kept) + "\n")
    many = len(ks) > 1
    conclusion = "\n\n".join((f"**At K = {K}.** " if many else "") + mw.conclusion(*per_k[K][:2]) for K in ks)
    answer = "\n".join(mw.answer_table(rows, chosen, a.switches, k=K if many else None, head_line=i == 0)
                       for i, (K, (rows, chosen, _)) in enumerate(per_k.items()))
    glance = "\n".join(mw.glance_table(rows, chosen, a.switches, a.fixed_tasks, order=GLANCE_ORDER, k=K if many else None,
                                       head_line=i == 0)
                       for i, (K, (rows, chosen, _)) in enumerate(per_k.items()))
    fixed_md = ""
    for K, (rows, _, cost) in per_k.items():
        seeds = {t: int(fixed_df[(fixed_df.batch == K) & (fixed_df.label == a.reference) & (fixed_df.task == t)].seed.nunique())
                 for t in a.fixed_tasks}
        counts = ", ".join(f"{t} {n}" for t, n in seeds.items() if n)
        fixed_md += (f"## The fixed tasks{f' at K = {K}' if many else ''} ({a.reference}'s seeds: {counts}; mean ± 95% CI; "
                     f"ratio: to {a.reference}'s mean)\n\n" + mw.fixed_table(cost) + "\n\n")
        if a.separation:
            fixed_md += (f"## Which fixed tasks separate a method from {a.reference}{f' at K = {K}' if many else ''}\n\n"
                         f"A task separates a method from {a.reference} where their 95% intervals over seeds do not overlap, of the "
                         "iterations until the mean succeeds or of the samples' final success.\n\n"
                         + mw.separation_table(cost, a.reference, a.fixed_tasks) + "\n\n")
    text = (f"# Does MI weighting pay? The answer\n\n{a.header}\n\n"
            f"The rules ({a.rules}, written before the runs): the target is the mean re-succeeding within "
            f"{mw.WITHIN} iterations after the switch in >= {mw.SEEDS_NEEDED} of 10 seeds at "
            f"{' and at '.join(f'S = {S}' for S in a.switches)}, "
            f"and on each fixed task the samples ending at >= {mw.SAMPLE_SUCCESS:.0%} success (or, where {a.reference}'s "
            f"end below that, no lower than its less {mw.SLACK * 100:.0f} points) with the mean succeeding "
            f"within {mw.COST_RATIO}x {a.reference}'s iterations" + (", each K judged against the reference at that K" if many else "")
            + ".\n\n" + conclusion + "\n\n" + answer + "\n\n"
            "## At a glance (results/mi_weighting_answer.md's table; bold: what fails the target)\n\n"
            + glance + "\n\n" + fixed_md.rstrip("\n") + "\n"
            + kept_md)
    interrupts.check()  # a signal recorded during a lazy import: stop before writing anything
    try:
        atomic_write(out.with_suffix(".md"), text.encode())
        mw.front_plot([r._replace(label=f"{r.label} (K={K})" if many else r.label) for K in ks for r in per_k[K][0]],
                      out.with_suffix(".png"), a.switches)
    except OSError as e:
        raise cannot_write(a.out, e) from None
    print(text)
    return 0

