"""How far mi_em_blend's first update after the goal switch moves its mean, against the fit it blends towards.

    python sweeps/blend_step.py --root results/cpu_switch_runs --checkpoints results/switch_checkpoints \\
        --out results/blend_step.md --header "..."

mi_em_blend moves each timestep's marginal towards the reference EM fit (REPS weights, the same
samples) by its relevance e_t, then projects the blended trajectory distribution back through the
basis by least squares (promp.blend_per_timestep). After the switch the reward starts to count the
end point, so the step that matters is the mean's at the last record. For every switch task under
--root with an mi_em_blend run (label --label) and every seed, the batch of iteration S (the first
scored with the new goal) is re-simulated from the checkpoint at the switch
(switch_timing.resimulate_switch, checked against the run's log) and the update made twice from it:
the blend's (what the run did) and its reference fit alone. So is a batch drawn from the same
distribution but scored with the old reward (the variant in force at iteration S - 1, with that
iteration's key: what the updates before the switch saw). Per seed:

- before the switch (the old reward): e_T, the relevance at the last record, and the share of
  the end point's spread each update keeps (the root of the trace of the mean trajectory's
  covariance at the last record, without Sigma_y, after the update over before it), the blend's
  and the reference fit's: what the blend was meant to keep and what it keeps; and what
  blend_per_timestep keeps when the fit it blends towards is the current distribution itself
  (nothing to move towards, so whatever it loses the projection loses: the two independent
  draws mixed by sqrt(1 - e_t) and sqrt(e_t) keep every timestep's variance, but the least-squares
  fit through the basis mixes neighbouring timesteps, whose e_t differ);
- e_t of the switch batch (`_relevance.relevance`, checked against the logged relevance_mean): its mean
  over timesteps, its value at the last record, and the share of timesteps with e_t >= 0.5;
- the mean trajectory's step at the last record in joint space (rad, norm over the joints): the
  blend's, the reference fit's, and their ratio. Without the projection the ratio would be e_T
  (the marginal at T moves by e_T towards the reference's); the projection ties the last record to
  its neighbours through the overlapping basis functions, where e_t is smaller;
- the distance of the mean trajectory's end effector from the new goal (m): before the update,
  after the blend's, after the reference fit's.

Writes the table (mean ± 95% Student-t CI over seeds) to --out (renamed into place whole) and
prints it. Exit status: 0 written, 2 bad input (no such runs or checkpoints), 6 --out cannot be
written, 130 interrupted (Ctrl-C or SIGTERM, at any instant: one line).
"""
from __future__ import annotations

from mjx_mips.experiment import interrupts  # the standard library only


import argparse
import dataclasses
import pathlib
import sys

import numpy as np

from mjx_mips.experiment.results import mean_ci
from mjx_mips.commands.common import CANNOT_WRITE, Refused, fail
from mjx_mips.commands.switch_timing import add_run_arguments, resimulate_switch, switch_of, switch_runs
from mjx_mips.commands.tabulate import print_and_write

COLUMNS = (("old_e_last", "old reward: e_T", 2), ("old_kept_blend", "std at T kept, blend", 3),
           ("old_kept_reference", "std at T kept, reference fit", 3), ("old_kept_self", "kept, blended with itself", 3), ("e_mean", "mean e_t", 2), ("e_last", "e_T", 2), ("e_half", "share e_t >= 0.5", 2),
           ("step_blend", "step at T, blend (rad)", 3), ("step_reference", "step at T, reference fit (rad)", 3),
           ("step_ratio", "blend / reference", 2), ("goal_before", "goal distance before (m)", 3),
           ("goal_blend", "after the blend (m)", 3), ("goal_reference", "after the reference fit (m)", 3))


def reference_fit_of(method):
    """The EM fit an mi_em_blend instance blends towards, as a method of its own (same parameters,
    same REPS weights and delta): its update is the blend's before blend_per_timestep."""
    from mjx_mips.methods._em import EMMethod

    @dataclasses.dataclass(frozen=True)
    class ReferenceFit(type(method)):
        def update(self, state, batch, d):
            return EMMethod.update(self, state, batch, d)

    return ReferenceFit(**{f.name: getattr(method, f.name) for f in dataclasses.fields(method)})


def first_step(runs_root: pathlib.Path, ckpt_root: pathlib.Path, task_name: str, label: str, logged) -> dict | None:
    """The per-seed quantities of the module docstring for <task>/<label>. -> {column: [n]} or None
    if a seed's checkpoint at the switch is missing."""
    import jax
    import jax.numpy as jnp

    from mjx_mips.methods._relevance import relevance
    from mjx_mips.methods.mi_em_blend import MIEMBlend
    from mjx_mips.promp import blend_per_timestep, mean_trajectory, trajectory_covariance
    from mjx_mips.rollout import make_rollout
    from mjx_mips.search import batch_of, iteration_keys, seed_keys, seed_of

    again = resimulate_switch(runs_root, ckpt_root, task_name, label, logged)
    if again is None:
        return None
    task, exp, method, search, at_switch, sampled, seeds = again
    if not isinstance(method, MIEMBlend):
        raise ValueError(f"--label={label!r} ran {exp.method}, not mi_em_blend")
    reference = reference_fit_of(method)
    n, S = len(seeds), task.switch_iteration
    out = {key: [] for key, _, _ in COLUMNS}
    means = []

    def seed_batch(phase, s: int):
        """Seed s's state after ask and the Batch its method is told, of a rollout phase's output."""
        return seed_of(phase.state, s, n), batch_of(seed_of(phase.rollout, s, n), seed_of(phase.W, s, n), exp.run.fit_to, exp.mi)

    for s, seed in enumerate(seeds):
        state, batch = seed_batch(sampled, s)
        blended, _ = method.tell(state, batch)
        fitted, _ = reference.tell(state, batch)
        e = np.asarray(relevance(method.params, batch), np.float64)
        row = logged[(logged.seed == seed) & (logged.iteration == S)]
        if not np.isclose(e.mean(), float(row.relevance_mean.iloc[0]), rtol=1e-4, atol=1e-6):
            raise ValueError(f"{task_name}/{label} seed {seed}: re-computed mean relevance {e.mean()} differs from "
                             f"the logged {float(row.relevance_mean.iloc[0])}")
        last = {k: np.asarray(mean_trajectory(p.promp)[0][-1], np.float64) for k, p in
                (("before", state), ("blend", blended), ("reference", fitted))}
        out["e_mean"].append(e.mean())
        out["e_last"].append(e[-1])
        out["e_half"].append(np.mean(e >= 0.5))
        out["step_blend"].append(np.linalg.norm(last["blend"] - last["before"]))
        out["step_reference"].append(np.linalg.norm(last["reference"] - last["before"]))
        out["step_ratio"].append(out["step_blend"][-1] / out["step_reference"][-1])
        means += [state.promp.mu_w, blended.promp.mu_w, fitted.promp.mu_w]
    # The same distribution under the old reward: what each update before the switch did to the end point.
    before = search.rollout_phase(at_switch, iteration_keys(seed_keys(seeds if n > 1 else seeds[0]), S - 1), S - 1)

    def end_std(promp) -> float:
        return float(np.sqrt(np.trace(np.asarray(trajectory_covariance(promp, include_noise=False)[0][-1], np.float64))))

    for s in range(n):
        state, batch = seed_batch(before, s)
        e = relevance(method.params, batch)
        was = end_std(state.promp)
        out["old_e_last"].append(float(e[-1]))
        out["old_kept_blend"].append(end_std(method.tell(state, batch)[0].promp) / was)
        out["old_kept_reference"].append(end_std(reference.tell(state, batch)[0].promp) / was)
        out["old_kept_self"].append(end_std(blend_per_timestep(state.promp, state.promp, e)) / was)
    variant = task.at_iteration(S)
    goal = np.asarray(variant.targets[-1].point, np.float64)
    ends = np.asarray(jax.device_get(make_rollout(variant)(jnp.stack(means)).ee[:, -1, :]), np.float64).reshape(n, 3, 3)
    for k, which in enumerate(("goal_before", "goal_blend", "goal_reference")):
        out[which] = list(np.linalg.norm(ends[:, k] - goal, axis=1))
    return {k: np.asarray(v, np.float64) for k, v in out.items()}


def table(results: dict) -> str:
    """{(task, S, n seeds): {column: [n]}} -> a markdown table, one row per task."""
    lines = ["| task | S | seeds | " + " | ".join(title for _, title, _ in COLUMNS) + " |",
             "|---|---:|---:|" + "---:|" * len(COLUMNS)]
    for (task, S, n), cols in sorted(results.items(), key=lambda kv: kv[0][1]):
        cells = []
        for key, _, digits in COLUMNS:
            m, h = mean_ci(cols[key])
            cells.append(f"{m:.{digits}g} ± {h:.{digits}g}" if np.isfinite(h) else f"{m:.{digits}g}")
        lines.append(f"| {task} | {S} | {n} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_run_arguments(p)
    p.add_argument("--label", default="mi_em_blend", help="the run label of the mi_em_blend runs")
    p.add_argument("--out", default="results/blend_step.md")
    p.add_argument("--header", default="", help="text put above the table (command, machine, date)")
    a = p.parse_args(argv)
    out = pathlib.Path(a.out)
    if out.is_dir() or not out.parent.is_dir():  # said before the re-simulation, not after
        why = "it is a folder" if out.is_dir() else f"{out.parent} is not a folder"
        return fail(Refused(f"cannot write --out={a.out}: {why}", CANNOT_WRITE))
    root, ckpts = pathlib.Path(a.root), pathlib.Path(a.checkpoints)
    df = switch_runs(root)
    df = df[df.label == a.label] if not df.empty else df
    if df.empty:
        print(f"error: --label={a.label!r}: no runs of a switch task with that label under {root}", file=sys.stderr)
        return 2
    results = {}
    for task, g in df.groupby("task"):
        cols = first_step(root, ckpts, task, a.label, g)
        if cols is None:
            print(f"note: {task}/{a.label}: no checkpoints at the switch; left out", file=sys.stderr)
        else:
            results[(task, switch_of(task), len(cols["e_mean"]))] = cols
    if not results:
        print(f"error: no checkpoints at the switch for {a.label} under {root} or {ckpts}", file=sys.stderr)
        return 2
    text = ("# mi_em_blend's first update after the goal switch, against the fit it blends towards\n\n"
            f"{a.header}\n\nMean ± 95% Student-t CI over seeds. The step is the mean trajectory's at the last record "
            "(joint space); the goal distance is the mean trajectory's end effector from the new goal "
            "(`sweeps/blend_step.py` says how each is made).\n\n" + table(results) + "\n")
    interrupts.check()  # a signal recorded during a lazy import: stop before writing anything
    try:
        print_and_write(text, out)
    except OSError as e:
        return fail(Refused(f"cannot write --out={a.out}: {e.strerror or e}", CANNOT_WRITE))
    return 0

