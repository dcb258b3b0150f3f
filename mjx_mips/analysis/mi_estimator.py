"""The equal-frequency MI estimator (mjx_mips.mi) measured against known answers: bias and spread
over K and B (`python sweeps/mi_estimator.py`; results/mi_estimator.md).

For (x, r) bivariate normal with correlation rho, `binned_truth` is the population MI of the B x B
equal-frequency histogram (the cell probabilities at the marginal quantiles, from the normal
CDF), the value the estimator is unbiased for at best; `estimates` draws `reps` data sets of K
points and estimates it; `separation_table` says how well the estimates tell an informative
rho from an uninformative one, per K and B.
"""
from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from mjx_mips import mi

KS = (64, 256, 1024, 4096, 16384)


BINS = (4, 8, 16)


RHOS = (0.0, 0.5, 0.9)


def binned_truth(rho: float, n_bins: int) -> float:
    """The MI (nats) of the B x B equal-frequency discretisation of a bivariate normal."""
    from scipy.stats import multivariate_normal, norm

    edges = norm.ppf(np.linspace(0, 1, n_bins + 1))
    edges[0], edges[-1] = -12.0, 12.0
    dist = multivariate_normal(mean=[0, 0], cov=[[1, rho], [rho, 1]])
    F = np.array([[dist.cdf([a, b]) for b in edges] for a in edges])
    p = F[1:, 1:] - F[:-1, 1:] - F[1:, :-1] + F[:-1, :-1]
    p = np.clip(p, 0, None)
    p /= p.sum()
    q = np.full(n_bins, 1.0 / n_bins)
    nz = p > 0
    return float(np.sum(p[nz] * np.log(p[nz] / np.outer(q, q)[nz])))


@functools.partial(jax.jit, static_argnames=("K", "n_bins", "miller_madow", "reps"))
def estimates(key, rho, K: int, n_bins: int, miller_madow: bool, reps: int):
    """`reps` estimates of MI(x; r) from K samples each. -> [reps]."""

    def one(k):
        z = jax.random.normal(k, (2, K))
        x = z[0]
        r = rho * z[0] + jnp.sqrt(1 - rho**2) * z[1]
        return mi.binned_mi(x, r, n_bins, miller_madow=miller_madow)

    return jax.vmap(one)(jax.random.split(key, reps))


def _separation(hi: tuple, lo: tuple) -> str:
    """(mean at hi - mean at lo) / std at lo, one decimal; "n/a" where lo's estimates all agree
    (std 0, e.g. two data sets of a few reps giving the same bins), which no ratio describes."""
    (m_hi, _), (m_lo, s_lo) = hi, lo
    return "n/a" if s_lo == 0 else f"{(m_hi - m_lo) / s_lo:.1f}"


def separation_table(stats: dict, hi: float, lo: float, auto: bool = False) -> list[str]:
    """How well the estimator tells rho = hi from rho = lo: (mean at hi - mean at lo) / std at lo,
    per K and B, plug-in | Miller-Madow. stats: {(K, B, rho, miller_madow): (mean, std)}. -> Markdown lines."""
    lines = ["", f"## Telling rho = {hi} from rho = {lo}: (mean at {hi} - mean at {lo}) / std at {lo}, plug-in | Miller-Madow", "",
             "| K | " + " | ".join(f"B={B}" for B in BINS) + (" | auto n_bins |" if auto else " |"),
             "|---|" + "---|" * (len(BINS) + auto)]
    for K in KS:
        cells = []
        for B in BINS:
            if (K, B, lo, False) not in stats:
                cells.append("-")
                continue
            cells.append(" \\| ".join(_separation(stats[(K, B, hi, mm)], stats[(K, B, lo, mm)]) for mm in (False, True)))
        lines.append(f"| {K} | " + " | ".join(cells) + (f" | {mi.auto_n_bins(K)} |" if auto else " |"))
    return lines
