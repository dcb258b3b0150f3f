"""How far mi_em_blend's first update after the goal switch moves its mean, against the fit it
blends towards (`python sweeps/blend_step.py`; results/blend_step.md).

`first_step` re-simulates each seed's batch at the switch from its kept checkpoint and tells it
to mi_em_blend and to `reference_fit_of(method)` (the same EM fit without the blend); `table`
puts the per-seed quantities (COLUMNS) as mean ± 95% CI per task. The command's docstring defines
each column.
"""
from __future__ import annotations

import dataclasses
import pathlib

import numpy as np

from mjx_mips.analysis.switch_timing import resimulate_switch
from mjx_mips.experiment.results import mean_ci

COLUMNS = (("old_e_last", "old reward: e_T", 2), ("old_kept_blend", "std at T kept, blend", 3),
           ("old_kept_reference", "std at T kept, reference fit", 3), ("old_kept_self", "kept, blended with itself", 3), ("e_mean", "mean e_t", 2), ("e_last", "e_T", 2), ("e_half", "share e_t >= 0.5", 2),
           ("step_blend", "step at T, blend (rad)", 3), ("step_reference", "step at T, reference fit (rad)", 3),
           ("step_ratio", "blend / reference", 2), ("goal_before", "goal distance before (m)", 3),
           ("goal_blend", "after the blend (m)", 3), ("goal_reference", "after the reference fit (m)", 3))


def reference_fit_of(method):
    """The EM fit an mi_em_blend instance blends towards, as a method of its own (same parameters,
    same REPS weights and delta): its update is the blend's before blend_per_timestep."""
    from mjx_mips.methods import EMMethod

    @dataclasses.dataclass(frozen=True)
    class ReferenceFit(type(method)):
        def update(self, state, batch, d):
            return EMMethod.update(self, state, batch, d)

    return ReferenceFit(**{f.name: getattr(method, f.name) for f in dataclasses.fields(method)})


def first_step(runs_root: pathlib.Path, ckpt_root: pathlib.Path, task_name: str, label: str, logged) -> dict | None:
    """The per-seed quantities of <task>/<label> (COLUMNS; mjx_mips/commands/blend_step.py says how
    each is made). -> {column: [n]}, or None if a seed's checkpoint at the switch is missing."""
    import jax
    import jax.numpy as jnp

    from mjx_mips.methods import relevance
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
    out = {key: [] for key, _, _ in COLUMNS} | {"e_mean_logged": []}  # the last: what the run logged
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
        # Kept, not checked: the batch is checked (resimulate_switch, on its mean trajectory's
        # reward, which float rounding moves continuously), while e_t comes from rank-binned MI,
        # which the same rounding can move by whole samples (two near-tied returns swapping bins).
        out["e_mean_logged"].append(float(row.relevance_mean.iloc[0]))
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
