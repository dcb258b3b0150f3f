"""When does kept exploration pay? The gain in re-learning after a goal appears, against when it
appears (`python sweeps/switch_timing.py`; results/switch_timing.md).

The runs are viapoint_switch* searches (the goal counts from iteration S). Per label and seed:
the iterations after S until the mean trajectory (and the samples) succeed again (`resuccess`),
censored at the horizon for a seed that never does (`censored`); the gain of a method is the
reference's mean minus the method's, with a Welch 95% CI (`welch_diff`, `gains`). The end points
at the switch (`endpoint_stats`) re-simulate the checkpoint kept at S (`resimulate_switch`).
"""
from __future__ import annotations

import math
import pathlib

import numpy as np

from mjx_mips.analysis.learning_curves import switch_of
from mjx_mips.experiment.results import iterations_to, load_runs, mean_ci
from mjx_mips.experiment.store import atomic_savefig

MEAN_SUCCESS = ("mean_traj_success", 1.0)


SAMPLE_SUCCESS = ("success_rate", 0.5)


def switch_runs(root: pathlib.Path):
    """load_runs(root) with the rows of switch tasks only (an empty frame if none)."""
    df = load_runs(root)
    return df[np.array([switch_of(t) is not None for t in df.task], bool)] if not df.empty else df


def resuccess(df, switch: int, metric: str, threshold: float):
    """Rows of one task -> {label: (iterations after the switch per seed, NaN where never; horizon)}.
    horizon: the fewest iterations any seed of the label ran after the switch."""
    out = {}
    for label, g in sorted(df.groupby("label")):
        its, horizons = [], []
        for _, r in sorted(g.groupby("seed")):
            n = iterations_to(r, metric, threshold, switch)
            its.append(math.nan if n is None else float(n))
            horizons.append(int(r.iteration.max()) + 1 - switch)
        out[label] = (np.asarray(its), min(horizons))
    return out


def censored(values, horizon: int) -> tuple[np.ndarray, int]:
    """Never-reached seeds (NaN) as horizon + 1 iterations (a lower bound) -> (values, how many)."""
    v = np.asarray(values, dtype=np.float64)
    miss = np.isnan(v)
    return np.where(miss, horizon + 1.0, v), int(miss.sum())


def welch_diff(a, b) -> tuple[float, float]:
    """mean(a) - mean(b) and the half-width of its 95% Welch (unequal variances) CI. NaN width
    where a sample has one value; 0 where both have no spread."""
    from scipy import stats

    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    d = float(a.mean() - b.mean())
    if a.size < 2 or b.size < 2:
        return d, math.nan
    va, vb = a.var(ddof=1) / a.size, b.var(ddof=1) / b.size
    se2 = va + vb
    if se2 == 0:
        return d, 0.0
    dof = se2**2 / (va**2 / (a.size - 1) + vb**2 / (b.size - 1))
    return d, float(stats.t.ppf(0.975, dof) * math.sqrt(se2))


def gains(df, switch: int, reference: str, metric: str, threshold: float) -> dict:
    """Per label of one task: mean ± CI of the (censored) iterations to re-succeed, how many seeds
    never did, and the gain over `reference` (reference minus label) ± its Welch CI."""
    per = resuccess(df, switch, metric, threshold)
    if reference not in per:
        raise KeyError(f"no runs labelled {reference!r} (the reference) in this task")
    ref, ref_h = per[reference]
    ref_c, _ = censored(ref, ref_h)
    out = {}
    for label, (its, horizon) in per.items():
        c, n_never = censored(its, horizon)
        gain = None if label == reference else welch_diff(ref_c, c)
        out[label] = {"mean": mean_ci(c), "n": c.size, "never": n_never, "horizon": horizon, "gain": gain,
                      "censored_gain": gain is not None and (n_never > 0 or int(np.isnan(ref).sum()) > 0)}
    return out


# ---- the distribution at the switch, re-simulated from its checkpoints ------------------------
def switch_checkpoint(run: pathlib.Path, caught: pathlib.Path, switch: int) -> pathlib.Path | None:
    """The checkpoint of the distribution in force at the switch: the one the run kept
    (keep_checkpoints=true: <run>/checkpoints/it<S>.npz), else one caught while the run passed
    iteration S (`caught`), else None."""
    from mjx_mips.experiment.store import KEPT_CHECKPOINTS, kept_checkpoint_name

    for path in (run / KEPT_CHECKPOINTS / kept_checkpoint_name(switch), caught):
        if path.exists():
            return path
    return None


def resimulate_switch(runs_root: pathlib.Path, ckpt_root: pathlib.Path, task_name: str, label: str, logged):
    """The batch of iteration S of every seed of <task>/<label>, re-simulated from the checkpoints
    of the distribution at the switch as the run made it (the seeds as one program), and checked
    against the run's logged mean-trajectory reward at S. logged: that label's rows.
    -> (task, exp, method, search, state, sampled, seeds) with state and sampled as the search
    returns them for len(seeds) seeds, or None if any seed's checkpoint is missing."""
    import jax
    import jax.numpy as jnp

    from mjx_mips.experiment.packed import locate
    from mjx_mips.experiment.store import SEED_FOLDER, experiment_of, read_checkpoint, read_run, restore_state
    from mjx_mips.experiment.train import search_of
    from mjx_mips.search import iteration_keys, seed_keys
    from mjx_mips.tasks import get_task

    runs_root = locate(runs_root)  # a folder, or a packed root (experiment/packed.py)
    seeds = sorted(int(m.group(1)) for p in (runs_root / task_name / label).glob("seed*") if (m := SEED_FOLDER.match(p.name)))
    task = get_task(task_name)
    S = task.switch_iteration
    paths = [switch_checkpoint(runs_root / task_name / label / f"seed{s}", ckpt_root / task_name / label / f"seed{s}.npz", S)
             for s in seeds]
    if not seeds or None in paths:
        return None
    exp = experiment_of(read_run(runs_root / task_name / label / f"seed{seeds[0]}"))
    n = len(seeds)
    search = search_of(exp, task, n_seeds=n, shard=False)
    like = search.method.init(task.init_promp())
    states = []
    for p in paths:
        ck = read_checkpoint(p)
        if ck.iteration != S:
            raise ValueError(f"{p} holds iteration {ck.iteration}, not the switch ({S})")
        states.append(restore_state(ck, like, p))
    state = search.place(jax.tree.map(lambda *x: jnp.stack(x), *states) if n > 1 else states[0])
    keys = seed_keys(seeds if n > 1 else seeds[0])
    sampled = search.rollout_phase(state, iteration_keys(keys, S), S)
    # The same check the run's own log allows: its mean trajectory's reward at iteration S.
    got = np.atleast_1d(np.asarray(sampled.evaluation["mean_traj_reward"], np.float64))
    want = np.array([float(logged[(logged.seed == s) & (logged.iteration == S)].mean_traj_reward.iloc[0]) for s in seeds])
    if not np.allclose(got, want, rtol=1e-5, atol=1e-7):
        raise ValueError(f"{task_name}/{label}: re-simulated mean-trajectory rewards {got} differ from the logged {want}")
    return task, exp, search.method, search, state, sampled, seeds


def endpoint_stats(runs_root: pathlib.Path, ckpt_root: pathlib.Path, task_name: str, label: str, logged) -> dict | None:
    """The end points of the batch of iteration S of every seed of <task>/<label>, re-simulated
    (resimulate_switch). -> per-seed arrays (mjx_mips/commands/switch_timing.py says which), or
    None if any seed's checkpoint is missing."""
    import jax
    import jax.numpy as jnp

    from mjx_mips.rollout import make_rollout

    again = resimulate_switch(runs_root, ckpt_root, task_name, label, logged)
    if again is None:
        return None
    task, _, _, _, state, sampled, seeds = again
    n, S = len(seeds), task.switch_iteration
    variant = task.at_iteration(S)
    goal = np.asarray(variant.targets[-1].point, np.float64)
    M = task.n_weights
    W = np.asarray(sampled.W, np.float64).reshape(n, -1, M)
    mu = np.asarray(state.promp.mu_w, np.float64).reshape(n, M)
    rows = jnp.asarray(np.concatenate([W.reshape(-1, M), mu]), jnp.float32)
    ro = jax.device_get(make_rollout(variant)(rows))
    K = W.shape[1]
    ee = np.asarray(ro.ee[:, -1, :], np.float64)
    finite = np.asarray(ro.finite)
    ends, valid, mean_end = ee[: n * K].reshape(n, K, 3), finite[: n * K].reshape(n, K), ee[n * K :]
    stats = {k: [] for k in ("end_spread", "centroid_goal", "mean_traj_goal", "median_goal", "within_1cm", "within_5cm")}
    for s in range(n):
        e = ends[s][valid[s]]
        c = e.mean(axis=0)
        d = np.linalg.norm(e - goal, axis=1)
        stats["end_spread"].append(float(np.sqrt(np.mean(np.sum((e - c) ** 2, axis=1)))))
        stats["centroid_goal"].append(float(np.linalg.norm(c - goal)))
        stats["mean_traj_goal"].append(float(np.linalg.norm(mean_end[s] - goal)))
        stats["median_goal"].append(float(np.median(d)))
        stats["within_1cm"].append(float(np.mean(d <= 0.01)))
        stats["within_5cm"].append(float(np.mean(d <= 0.05)))
    return {k: np.asarray(v) for k, v in stats.items()} | {"seeds": seeds}


# ---- output ------------------------------------------------------------------------------------
def _cell(mean: float, half: float, digits: int = 3) -> str:
    return f"{mean:.{digits}g}" if math.isnan(half) else f"{mean:.{digits}g} ± {half:.2g}"


def _its_cell(g: dict) -> str:
    m, h = g["mean"]
    never = f", {g['never']} never (as {g['horizon'] + 1})" if g["never"] else ""
    return f"{_cell(m, h)} ({g['n'] - g['never']}/{g['n']}{never})"


def _gain_cell(g: dict) -> str:
    if g["gain"] is None:
        return "(reference)"
    d, h = g["gain"]
    return _cell(d, h) + (" (censored)" if g["censored_gain"] else "")


def tables(df, reference: str, endpoints: dict) -> tuple[str, dict]:
    """The Markdown of every switch task, and {(task, label): gains} for the plot."""
    parts, data = [], {}
    tasks = sorted((t for t in df.task.unique() if switch_of(t) is not None), key=switch_of)
    for task in tasks:
        g = df[df.task == task]
        S = switch_of(task)
        K = int(g.batch.iloc[0])
        mean_g = gains(g, S, reference, *MEAN_SUCCESS)
        samp_g = gains(g, S, reference, *SAMPLE_SUCCESS)
        head = ["method", "seeds", "mean trajectory: iterations to success after", "rollouts", f"gain over {reference} (iterations)",
                "samples: iterations to 50% after", "rollouts", f"gain over {reference} (iterations)"]
        lines = [f"## {task}: the goal counts from iteration {S} on (K = {K}, {int(g.iteration.max()) + 1} iterations)", "",
                 "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for label in sorted(mean_g):
            a, b = mean_g[label], samp_g[label]
            ra = _cell(a["mean"][0] * K, a["mean"][1] * K)
            rb = _cell(b["mean"][0] * K, b["mean"][1] * K)
            lines.append("| " + " | ".join([label, str(a["n"]), _its_cell(a), ra, _gain_cell(a), _its_cell(b), rb, _gain_cell(b)]) + " |")
            data[(task, label)] = {"S": S, "mean": a, "samples": b}
        head = ["method", "end-point spread (m)", "centroid to goal (m)", "mean trajectory's end to goal (m)",
                "samples' median distance to goal (m)", "samples within 1 cm", "within 5 cm"]
        ep_lines = ["", f"The distribution in force at iteration {S} (after {S} updates on the old reward), its batch {S} "
                    "re-simulated from the checkpoints (mean ± 95% CI over seeds):", "",
                    "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        any_ep = False
        for label in sorted(mean_g):
            ep = endpoints.get((task, label))
            if ep is None:
                continue
            any_ep = True
            data[(task, label)]["endpoints"] = ep
            cells = [_cell(*mean_ci(ep[k])) for k in ("end_spread", "centroid_goal", "mean_traj_goal", "median_goal")]
            cells += [_cell(*mean_ci(ep[k]), digits=2) for k in ("within_1cm", "within_5cm")]
            ep_lines.append("| " + " | ".join([label] + cells) + " |")
        parts.append("\n".join(lines + (ep_lines if any_ep else [])) + "\n")
    return "\n".join(parts), data


def plot(data: dict, reference: str, path: pathlib.Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = sorted({lab for (_, lab) in data if lab != reference})
    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    for ax, key, title in ((axes[0], "mean", "mean trajectory succeeds again"), (axes[1], "samples", "samples reach 50% again")):
        for j, lab in enumerate(labels):
            pts = sorted((v["S"], v[key]["gain"], v[key]["censored_gain"]) for (t, la), v in data.items() if la == lab)
            x = np.array([p[0] for p in pts], float) * (1 + 0.03 * (j - len(labels) / 2))  # spread the bars apart
            y = np.array([p[1][0] for p in pts])
            h = np.nan_to_num(np.array([p[1][1] for p in pts]))
            line = ax.errorbar(x, y, yerr=h, marker="o", capsize=3, label=lab)
            for xi, yi, cen in zip(x, y, (p[2] for p in pts)):
                if cen:
                    ax.plot(xi, yi, marker="o", mfc="white", color=line[0].get_color())
        ax.axhline(0, color="k", lw=0.8)
        ax.set_xscale("log")
        ax.set_xticks(sorted({v["S"] for v in data.values()}), [str(s) for s in sorted({v["S"] for v in data.values()})])
        ax.set_xlabel("switch iteration S")
        ax.set_ylabel(f"gain: {reference} minus method (iterations)")
        ax.set_title(title + " (open: censored)", fontsize=10)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    ax = axes[2]
    for lab in sorted({lab for (_, lab) in data}):
        pts = sorted((v["S"], mean_ci(v["endpoints"]["end_spread"])) for (t, la), v in data.items() if la == lab and "endpoints" in v)
        if pts:
            ax.errorbar([p[0] for p in pts], [p[1][0] for p in pts], yerr=np.nan_to_num([p[1][1] for p in pts]), marker="o",
                        capsize=3, label=lab)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("switch iteration S")
    ax.set_ylabel("end-point spread at the switch (m)")
    ax.set_title("what is kept: end-point spread of the distribution at S", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.suptitle("viapoint_switch: gain over the reference against the switch time (mean, 95% CI over seeds)")
    fig.tight_layout()
    atomic_savefig(fig, path)  # a kill leaves the old picture or the new one
    plt.close(fig)
