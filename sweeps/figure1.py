"""Reproduce the paper's Fig. 1 on the `synthetic` task, plus the MI profile and a std table.

    python sweeps/figure1.py                       # -> results/figure1.png, results/figure1.md

Left: the data (random trajectories with high variance around the via-point and at the end),
their least-squares fits, the ML ProMP's mean and std band, the via-point. Right: the ProMP
fitted by the MI-weighted EM (black) against the reference reward-weighted EM [6] (green), for
each E-step variant. A third panel shows MI_t and eta_t = trace(Cov y_t) MI_t. The table gives
the fitted std at the via-point and at the end for every method and variant.

Both methods start from the least-squares ML ProMP and run `--em-iters` EM iterations on the
same data with the same REPS weights d_k (epsilon), so they differ only in delta_kt:
  reference:          delta_kt = d_k
  reference (r = d):  delta_kt proportional to R_k - min R (the paper's "r = d")
  MI:                 delta_kt = eta_t d_k
"""
from __future__ import annotations

import argparse
import pathlib
import sys
import time

import numpy as np

import jax
import jax.numpy as jnp

from mjx_mips import em, promp as pm, reps
from mjx_mips.methods.reward_em import reward_proportional_weights
from mjx_mips.task import record_at
from tasks import synthetic


def fit_all(K: int, seed: int, epsilon: float, n_bins: int, em_iters: int, miller_madow: bool = False) -> dict:
    """Data, ML fit, MI profile and every method's fitted ProMP. -> dict of arrays and ProMPs."""
    task = synthetic.TASK
    Y, R = synthetic.sample_dataset(jax.random.PRNGKey(seed), K, task.horizon)
    phi, dphi = task.basis()
    ml = pm.fit(Y, phi, dphi)
    d, _ = reps.reps_weights(R, epsilon)
    mi_t, eta_t = em.mi_profile(Y, R, n_bins, miller_madow=miller_madow)
    delta_mi = em.mi_weights(Y, R, d, n_bins, miller_madow=miller_madow)
    T = task.horizon
    d_r = reward_proportional_weights(R, jnp.ones(K, bool))
    fits = {}
    for estep in ("trajectory", "weighted"):
        fits[f"reference [6], {estep}"] = em.em_fit(ml, Y, em.reward_weighted_delta(d, T), em_iters, estep)
        fits[f"reference [6] r=d, {estep}"] = em.em_fit(ml, Y, em.reward_weighted_delta(d_r, T), em_iters, estep)
        fits[f"MI (ours), {estep}"] = em.em_fit(ml, Y, delta_mi, em_iters, estep)
    return {"Y": Y, "R": R, "ml": ml, "mi_t": mi_t, "eta_t": eta_t, "fits": fits, "phi": phi}


def std_profile(p: pm.ProMP, with_noise: bool) -> np.ndarray:
    """Std of y_t under the ProMP [T] (1-D task), with or without the observation noise Sigma_y."""
    cov, _ = pm.trajectory_covariance(p, include_noise=with_noise)
    return np.sqrt(np.asarray(cov[:, 0, 0]))


def table(res: dict, t_via: int) -> str:
    head = "| method, E-step | std at via (Sigma_w) | std at end (Sigma_w) | std at via (+Sigma_y) | std at end (+Sigma_y) | end/via (Sigma_w) | mean at via |"
    lines = [head, "|" + "---|" * 7]
    for name, p in [("least-squares ML (data)", res["ml"])] + list(res["fits"].items()):
        s, sn = std_profile(p, False), std_profile(p, True)
        mean = np.asarray(pm.mean_trajectory(p)[0][:, 0])
        lines.append(
            f"| {name} | {s[t_via]:.4f} | {s[-1]:.4f} | {sn[t_via]:.4f} | {sn[-1]:.4f} | {s[-1] / s[t_via]:.2f} | {mean[t_via]:.4f} |"
        )
    return "\n".join(lines) + "\n"


def plot(res: dict, path: pathlib.Path, t_via: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    Y = np.asarray(res["Y"][..., 0])
    T = Y.shape[1]
    z = np.linspace(0, 1, T)
    W = pm.least_squares_weights(res["Y"], res["phi"])
    Yfit = np.asarray(pm.trajectories(W, res["phi"])[..., 0])
    fig, ax = plt.subplots(1, 4, figsize=(20, 4.2))

    n_show = min(60, Y.shape[0])
    ax[0].plot(z, Y[:n_show].T, color="0.75", lw=0.5)
    ax[0].plot(z, Yfit[:n_show].T, color="tab:blue", lw=0.4, alpha=0.5)
    m, s = np.asarray(pm.mean_trajectory(res["ml"])[0][:, 0]), std_profile(res["ml"], True)
    ax[0].plot(z, m, "k", lw=1.5)
    ax[0].fill_between(z, m - s, m + s, color="k", alpha=0.15)
    ax[0].plot(z[t_via], synthetic.VIA, "o", color="red", ms=7)
    ax[0].set_title(f"data ({Y.shape[0]} trajectories, grey) and least-squares fits (blue)")

    for a, estep in zip(ax[1:3], ("trajectory", "weighted")):
        curves = (
            (f"reference [6] r=d, {estep}", "tab:blue", "--"),
            (f"reference [6], {estep}", "tab:green", "-"),
            (f"MI (ours), {estep}", "k", "-"),
        )
        for name, color, ls in curves:
            p = res["fits"][name]
            m, s = np.asarray(pm.mean_trajectory(p)[0][:, 0]), std_profile(p, True)
            a.plot(z, m, color=color, lw=1.5, ls=ls, label=name)
            a.plot(z, m - s, color=color, lw=0.8, ls=ls)
            a.plot(z, m + s, color=color, lw=0.8, ls=ls)
            a.fill_between(z, m - s, m + s, color=color, alpha=0.12)
        a.plot(z[t_via], synthetic.VIA, "o", color="red", ms=7)
        a.set_title(f"fitted ProMP, mean ± std, E-step = {estep}")
        a.legend(fontsize=8, loc="lower center")

    ax[3].plot(z, np.asarray(res["mi_t"]), label="MI_t (nats)")
    eta = np.asarray(res["eta_t"])
    ax3b = ax[3].twinx()
    ax3b.plot(z, eta, color="tab:orange", label="eta_t = tr Cov(y_t) MI_t")
    ax[3].axvline(z[t_via], color="red", lw=0.8, ls=":")
    ax[3].set_title("MI between y_t and R, and eta_t")
    ax[3].legend(loc="upper left", fontsize=8)
    ax3b.legend(loc="upper right", fontsize=8)
    for a in ax:
        a.set_xlabel("phase")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--K", type=int, default=500, help="number of data trajectories")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--epsilon", type=float, default=0.5, help="REPS KL bound")
    p.add_argument("--n-bins", type=int, default=10)
    p.add_argument("--em-iters", type=int, default=20)
    p.add_argument("--out", default="results")
    a = p.parse_args(argv)
    if a.K < 4 or not 2 <= a.n_bins <= a.K // 2 or a.epsilon <= 0 or a.em_iters < 1:
        print(f"error: need K >= 4, 2 <= n_bins <= K/2, epsilon > 0, em_iters >= 1 (got {vars(a)})", file=sys.stderr)
        return 2
    out = pathlib.Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    t_via = record_at(synthetic.VIA_PHASE, synthetic.TASK.horizon)
    res = fit_all(a.K, a.seed, a.epsilon, a.n_bins, a.em_iters)
    plot(res, out / "figure1.png", t_via)
    mi = np.asarray(res["mi_t"])
    cmd = "python sweeps/figure1.py " + " ".join(argv if argv is not None else sys.argv[1:])
    md = (
        "# Fig. 1 of the paper, reproduced on `synthetic`\n\n"
        f"Made by `{cmd.strip()}` on {time.strftime('%Y-%m-%d')}, device: {jax.devices()[0].device_kind} "
        f"({jax.default_backend()}). K={a.K} trajectories, seed {a.seed}, REPS epsilon={a.epsilon}, "
        f"n_bins={a.n_bins}, {a.em_iters} EM iterations from the least-squares ML ProMP.\n\n"
        f"MI_t at the via-point (record {t_via}): {mi[t_via]:.3f} nats; at the end: {mi[-1]:.3f} nats; "
        f"max {mi.max():.3f} at phase {mi.argmax() / (len(mi) - 1):.2f}.\n\n"
        "![figure 1](figure1.png)\n\n" + table(res, t_via)
    )
    (out / "figure1.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
