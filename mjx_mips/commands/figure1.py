"""The paper's Fig. 1 on the `synthetic` task: the printed method, the two per-timestep variants and
both references, as a one-shot fit to a data set and after the sampling loop.

    python sweeps/figure1.py                       # -> results/figure1.png, results/figure1.md

One-shot (as the paper's figure): K = 500 random trajectories with high variance around the
via-point and at the end; every method starts from their least-squares ML ProMP and fits them
once (`--em-iters` EM iterations) with the same REPS weights d_k (epsilon), each through its own
`tell`. With REPS weights the reference already keeps the end-point variance there (d_k does not
depend on the end point), so the effect can only show where repeated reweighting makes the
reference lose it:

After the loop: `--iterations` iterations of K = `--batch` samples from the task's initial ProMP,
`--seeds` seeds (one program per method). Reported: std of y at the via-point and at the end
(mean and 95% CI over seeds) and their ratio to the reference [6] with REPS weights, the mean
trajectory's via-point error, and the samples' success rate. The paper's target: end-point std
>= 1.5x the reference's while the via-point is learned as well.

A third table varies how the variants read e_t (relevance with or without the trace factor,
debiasing, n_bins, Miller-Madow).

Writes <out>/figure1.png and <out>/figure1.md, each renamed into place whole. Exit status: 0
written, 2 bad input (an option), 6 --out cannot be written (a file, not a folder; read-only),
130 interrupted (Ctrl-C or SIGTERM, at any instant: one line).
"""
from __future__ import annotations

from mjx_mips.experiment import interrupts  # the standard library only


import argparse
import pathlib
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from mjx_mips import promp as pm
from mjx_mips.methods import SearchState, get_method
from mjx_mips.methods.base import Batch, floor_variance
from mjx_mips.mi import MISettings
from mjx_mips.search import seed_keys
from mjx_mips.commands.common import CANNOT_WRITE, Refused, fail
from mjx_mips.task import record_at
from mjx_mips.tasks import get_task, synthetic

# (label, method, its settings): the printed method, both references, the variants
METHODS = (
    ("reference [6] (REPS d_k)", "reward_em", {}),
    ("reference [6], r = d", "reward_em", {"weights": "reward"}),
    ("MI, as printed", "mi_em", {}),
    ("MI, weighted E-step", "mi_em", {"estep": "weighted"}),
    ("MI blend", "mi_em_blend", {}),
    ("MI tempered", "mi_em_tempered", {}),
)
# (label, method, its settings, MI settings): how the variants read e_t
CHOICES = (
    ("blend: MI, debiased, auto bins (default)", "mi_em_blend", {}, {}),
    ("blend: MI, not debiased", "mi_em_blend", {"debias": False}, {}),
    ("blend: eta (trace x MI), debiased", "mi_em_blend", {"relevance": "eta"}, {}),
    ("blend: eta, not debiased", "mi_em_blend", {"relevance": "eta", "debias": False}, {}),
    ("blend: MI, debiased, 8 bins", "mi_em_blend", {}, {"n_bins": 8}),
    ("blend: MI, debiased, 16 bins", "mi_em_blend", {}, {"n_bins": 16}),
    ("blend: MI, Miller-Madow", "mi_em_blend", {}, {"miller_madow": True}),
    ("tempered: MI, debiased (default)", "mi_em_tempered", {}, {}),
    ("tempered: eta, debiased", "mi_em_tempered", {"relevance": "eta"}, {}),
)


def std_profile(p: pm.ProMP) -> np.ndarray:
    """Std of y_t under the ProMP (1-D task, Sigma_w only). -> [T] (or [S, T] for stacked ProMPs)."""
    cov = jax.vmap(lambda q: pm.trajectory_covariance(q, include_noise=False)[0])(p) if p.mu_w.ndim == 2 else \
        pm.trajectory_covariance(p, include_noise=False)[0][None]
    return np.sqrt(np.asarray(cov[..., 0, 0]))


def mean_ci(x: np.ndarray) -> tuple[float, float]:
    from scipy import stats

    x = np.asarray(x, np.float64)
    if x.size < 2:
        return float(x.mean()), float("nan")
    return float(x.mean()), float(stats.t.ppf(0.975, x.size - 1) * x.std(ddof=1) / np.sqrt(x.size))


def one_shot(K: int, seed: int, epsilon: float, em_iters: int, mi: MISettings) -> dict:
    """Every method's fit of one data set, from the ML ProMP, through its own tell."""
    task = synthetic.TASK
    Y, R = synthetic.sample_dataset(jax.random.PRNGKey(seed), K, task.horizon)
    phi, dphi = task.basis()
    ml = pm.fit(Y, phi, dphi)
    valid = jnp.ones(K, bool)
    mi_t = mi.profile(Y, R, mask=valid)
    batch = Batch(jnp.zeros((K, ml.mu_w.shape[0])), Y, jnp.zeros(Y.shape[:2]), R, valid, mi_t,
                  mi.independence_level(K, Y.shape[2]))
    fits, e_t = {}, None
    for label, name, kw in METHODS:
        cls = get_method(name)
        method = cls(cls.Params(epsilon=epsilon, em_iters=em_iters, min_std=0.0, **kw), K, ml.mu_w.shape[0])
        state, info = jax.jit(method.tell)(SearchState(ml, floor_variance(ml, 0.0)), batch)
        fits[label] = state.promp
    from mjx_mips.methods._relevance import relevance

    e_t = relevance(get_method("mi_em_blend").Params(), batch)
    return {"Y": Y, "ml": ml, "fits": fits, "mi_t": mi_t, "e_t": e_t, "phi": phi}


def loop(name: str, kw: dict, mi_kw: dict, batch: int, iterations: int, seeds: int, epsilon: float) -> dict:
    """`iterations` of policy search on synthetic, `seeds` seeds as one program. -> final stats [S]."""
    from mjx_mips.experiment.train import experiment, search_of, steps

    task = get_task("synthetic")
    exp = experiment("synthetic", name, params={"epsilon": epsilon, **kw}, mi=mi_kw, batch=batch, iterations=iterations,
                     n_seeds=seeds)
    search = search_of(exp, task)
    state, keys = search.init(), seed_keys(list(range(seeds)))
    for step in steps(search, state, keys, 0, iterations):
        state, m = step.state, step.metrics
    t_via = record_at(synthetic.VIA_PHASE, task.horizon)
    std = std_profile(state.promp)  # [S, T]
    mean = np.asarray(jax.vmap(lambda p: pm.mean_trajectory(p)[0])(state.promp))[..., 0]
    return {"std": std, "std_via": std[:, t_via], "std_end": std[:, -1], "via_err": np.abs(mean[:, t_via] - synthetic.VIA),
            "success": np.asarray(m["success_rate"])}


def _cell(x) -> str:
    m, h = mean_ci(x)
    return f"{m:.4f}" if np.isnan(h) else f"{m:.4f} ± {h:.4f}"


def _cell_e(x) -> str:
    m, h = mean_ci(x)
    return f"{m:.1e}" if np.isnan(h) else f"{m:.1e} ± {h:.1e}"


def plot(shot: dict, loops: dict, path: pathlib.Path, t_via: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    Y = np.asarray(shot["Y"][..., 0])
    z = np.linspace(0, 1, Y.shape[1])
    fig, ax = plt.subplots(1, 4, figsize=(21, 4.3))
    ax[0].plot(z, Y[:60].T, color="0.75", lw=0.5)
    m, s = np.asarray(pm.mean_trajectory(shot["ml"])[0][:, 0]), std_profile(shot["ml"])[0]
    ax[0].plot(z, m, "k", lw=1.5)
    ax[0].fill_between(z, m - s, m + s, color="k", alpha=0.15)
    ax[0].plot(z[t_via], synthetic.VIA, "o", color="red", ms=7)
    ax[0].set_title(f"data ({Y.shape[0]} trajectories) and their ML ProMP, mean ± std")
    styles = {"reference [6] (REPS d_k)": ("tab:green", "-"), "reference [6], r = d": ("tab:blue", "--"),
              "MI, as printed": ("k", ":"), "MI blend": ("tab:red", "-"), "MI tempered": ("tab:purple", "-.")}
    for label, (color, ls) in styles.items():
        p = shot["fits"][label]
        m, s = np.asarray(pm.mean_trajectory(p)[0][:, 0]), std_profile(p)[0]
        ax[1].plot(z, m, color=color, ls=ls, lw=1.3, label=label)
        ax[1].fill_between(z, m - s, m + s, color=color, alpha=0.08)
    ax[1].plot(z[t_via], synthetic.VIA, "o", color="red", ms=7)
    ax[1].set_title("one-shot fit: mean ± std")
    ax[1].legend(fontsize=7, loc="lower center")
    for label, (color, ls) in styles.items():
        if label in loops:
            std = loops[label]["std"]
            ax[2].plot(z, std.mean(0), color=color, ls=ls, lw=1.5, label=label)
            ax[2].fill_between(z, std.min(0), std.max(0), color=color, alpha=0.12)
    ax[2].axvline(z[t_via], color="red", lw=0.8, ls=":")
    ax[2].set_yscale("log")
    ax[2].set_title("after the sampling loop: std of y_t (mean, range over seeds)")
    ax[2].legend(fontsize=7)
    ax[3].plot(z, np.asarray(shot["mi_t"]), label="MI_t (nats), one-shot data")
    ax[3].plot(z, np.asarray(shot["e_t"]), label="relevance e_t (debiased MI / max)")
    ax[3].axvline(z[t_via], color="red", lw=0.8, ls=":")
    ax[3].set_title("MI profile and relevance")
    ax[3].legend(fontsize=8)
    for a in ax:
        a.set_xlabel("phase")
    fig.tight_layout()
    from mjx_mips.experiment.store import atomic_savefig

    try:
        atomic_savefig(fig, path, dpi=110)  # a kill leaves the old picture or the new one
    finally:
        plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--K", type=int, default=500, help="trajectories of the one-shot data set")
    p.add_argument("--data-seed", type=int, default=1)
    p.add_argument("--epsilon", type=float, default=0.5, help="REPS KL bound")
    p.add_argument("--em-iters", type=int, default=20, help="EM iterations of the one-shot fit")
    p.add_argument("--batch", type=int, default=256, help="samples per iteration of the loop")
    p.add_argument("--iterations", type=int, default=40)
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--out", default="results")
    a = p.parse_args(argv)
    if a.K < 8 or a.batch < 8 or a.epsilon <= 0 or a.em_iters < 1 or a.iterations < 1 or a.seeds < 1:
        print(f"error: need K >= 8, batch >= 8, epsilon > 0, em_iters, iterations, seeds >= 1 (got {vars(a)})", file=sys.stderr)
        return 2
    t0 = time.time()
    out = pathlib.Path(a.out)
    try:
        out.mkdir(parents=True, exist_ok=True)  # before the work: a bad --out is said at once
    except OSError as e:
        return cannot_write(out, e)
    task = synthetic.TASK
    t_via = record_at(synthetic.VIA_PHASE, task.horizon)
    shot = one_shot(a.K, a.data_seed, a.epsilon, a.em_iters, MISettings())
    loops = {label: loop(name, kw, {}, a.batch, a.iterations, a.seeds, a.epsilon) for label, name, kw in METHODS}
    choices = {label: loop(name, kw, mi_kw, a.batch, a.iterations, a.seeds, a.epsilon) for label, name, kw, mi_kw in CHOICES}
    interrupts.check()  # a signal recorded during a lazy import: stop before writing anything
    try:
        plot(shot, loops, out / "figure1.png", t_via)
    except OSError as e:
        return cannot_write(out, e)

    command = " ".join(["python sweeps/figure1.py"] + list(argv if argv is not None else sys.argv[1:]))
    ref = shot["fits"]["reference [6] (REPS d_k)"]
    s_ref = std_profile(ref)[0]
    lines = [
        "# Fig. 1 of the paper on `synthetic`: the printed method, the per-timestep variants, both references",
        "",
        f"Made by `{command}` on {time.strftime('%Y-%m-%d')}, {jax.devices()[0].device_kind} ({jax.default_backend()}), "
        f"{time.time() - t0:.0f} s. REPS epsilon = {a.epsilon}; MI with `mi.n_bins=auto`; relevance e_t = debiased MI / max "
        "(the variants' default).",
        "",
        "![figure 1](figure1.png)",
        "",
        f"## One-shot fit: K = {a.K} trajectories (data seed {a.data_seed}), {a.em_iters} EM iterations from their ML ProMP",
        "",
        "| method | std at via | std at end | end / via | via std / reference's | end std / reference's | mean at via |",
        "|---|---|---|---|---|---|---|",
    ]
    for label, fit in [("least-squares ML (the data)", shot["ml"])] + list(shot["fits"].items()):
        s = std_profile(fit)[0]
        mean = np.asarray(pm.mean_trajectory(fit)[0][:, 0])
        lines.append(f"| {label} | {s[t_via]:.4f} | {s[-1]:.4f} | {s[-1] / s[t_via]:.2f} | {s[t_via] / s_ref[t_via]:.2f} | "
                     f"{s[-1] / s_ref[-1]:.2f} | {mean[t_via]:.4f} |")
    ref_loop = loops["reference [6] (REPS d_k)"]
    head = ["| method | std at via | std at end | end std / reference's | via error of the mean | samples' success |",
            "|---|---|---|---|---|---|"]
    lines += ["", f"## After the loop: {a.iterations} iterations of K = {a.batch}, {a.seeds} seeds (mean ± 95% CI)", ""] + head
    for label, r in loops.items():
        lines.append(f"| {label} | {_cell(r['std_via'])} | {_cell(r['std_end'])} | "
                     f"{np.mean(r['std_end']) / np.mean(ref_loop['std_end']):.2f} | {_cell_e(r['via_err'])} | {_cell(r['success'])} |")
    lines += ["", "## How the variants read e_t (after the same loop)", ""] + head
    for label, r in choices.items():
        lines.append(f"| {label} | {_cell(r['std_via'])} | {_cell(r['std_end'])} | "
                     f"{np.mean(r['std_end']) / np.mean(ref_loop['std_end']):.2f} | {_cell_e(r['via_err'])} | {_cell(r['success'])} |")
    md = "\n".join(lines) + "\n"
    from mjx_mips.experiment.store import atomic_write

    try:
        atomic_write(out / "figure1.md", md.encode())
    except OSError as e:
        return cannot_write(out, e)
    print(md)
    return 0


def cannot_write(out: pathlib.Path, e: OSError) -> int:
    """The one line of an --out that cannot be written. -> its exit status (6, as tabulate's)."""
    return fail(Refused(f"cannot write into --out={out}: {e.strerror or e}", CANNOT_WRITE))

