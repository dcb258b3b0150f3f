"""The paper's Fig. 1 on the `synthetic` task (`python sweeps/figure1.py`; results/figure1.md):
the printed method, the two per-timestep variants and both references, as a one-shot fit to one
data set (`one_shot`) and after the sampling loop (`loop`, through the one search loop,
`mjx_mips.experiment.train.steps`), and the figure of the standard deviations over time (`plot`).
"""
from __future__ import annotations

import pathlib

import jax
import jax.numpy as jnp
import numpy as np

from mjx_mips import promp as pm
from mjx_mips.experiment.results import mean_ci
from mjx_mips.methods import SearchState, get_method
from mjx_mips.methods.base import Batch, floor_variance
from mjx_mips.mi import MISettings
from mjx_mips.search import seed_keys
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

# the loop's smallest batch: every variant's bins hold two samples at least (mi.n_bins <= batch / 2)
MIN_BATCH = 2 * max(mi_kw.get("n_bins", 2) for *_, mi_kw in CHOICES)


def std_profile(p: pm.ProMP) -> np.ndarray:
    """Std of y_t under the ProMP (1-D task, Sigma_w only). -> [T] (or [S, T] for stacked ProMPs)."""
    cov = jax.vmap(lambda q: pm.trajectory_covariance(q, include_noise=False)[0])(p) if p.mu_w.ndim == 2 else \
        pm.trajectory_covariance(p, include_noise=False)[0][None]
    return np.sqrt(np.asarray(cov[..., 0, 0]))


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
    from mjx_mips.methods import relevance

    e_t = relevance(get_method("mi_em_blend").Params(), batch)
    return {"Y": Y, "ml": ml, "fits": fits, "mi_t": mi_t, "e_t": e_t, "phi": phi}


def loop(name: str, kw: dict, mi_kw: dict, batch: int, iterations: int, seeds: int, epsilon: float) -> dict:
    """`iterations` of policy search on synthetic, `seeds` seeds as one program. -> final stats [S]."""
    from mjx_mips.experiment.train import experiment, search_of, steps

    task = get_task("synthetic")
    exp = experiment("synthetic", name, params={"epsilon": epsilon, **kw}, mi=mi_kw, batch=batch, iterations=iterations,
                     n_seeds=seeds)
    search = search_of(exp, task)
    # one seed is laid out without a seed axis (search_of's layout): its key is [2], not [1, 2]
    state, keys = search.init(), seed_keys(list(range(seeds)) if seeds > 1 else 0)
    for step in steps(search, state, keys, 0, iterations):
        state, m = step.state, step.metrics
    promp = state.promp if seeds > 1 else jax.tree.map(lambda x: x[None], state.promp)  # [S, ...] either way
    t_via = record_at(synthetic.VIA_PHASE, task.horizon)
    std = std_profile(promp)  # [S, T]
    mean = np.asarray(jax.vmap(lambda p: pm.mean_trajectory(p)[0])(promp))[..., 0]
    return {"std": std, "std_via": std[:, t_via], "std_end": std[:, -1], "via_err": np.abs(mean[:, t_via] - synthetic.VIA),
            "success": np.atleast_1d(np.asarray(m["success_rate"]))}


def ci_cell(x, fmt: str = ".4f") -> str:
    """A table cell of values over seeds [S]: 'mean ± 95% CI half-width' in `fmt` (the mean alone for one seed)."""
    m, h = mean_ci(x)
    return f"{m:{fmt}}" if np.isnan(h) else f"{m:{fmt}} ± {h:{fmt}}"


def loop_row(label: str, stats: dict, reference: dict) -> str:
    """One Markdown row of the loop tables: `loop`'s final stats of a method (and of the reference,
    for the ratio of the end-point standard deviations)."""
    ratio = np.mean(stats["std_end"]) / np.mean(reference["std_end"])
    return (f"| {label} | {ci_cell(stats['std_via'])} | {ci_cell(stats['std_end'])} | {ratio:.2f} | "
            f"{ci_cell(stats['via_err'], '.1e')} | {ci_cell(stats['success'])} |")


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
