"""The equal-frequency MI estimator measured against known answers: bias and spread over K and B.

    python sweeps/mi_estimator.py                    # -> results/mi_estimator.md

Data with a known answer: (x, r) bivariate normal with correlation rho, K samples. Rank bins make
the estimate depend only on the copula, so any monotone transform of x or r gives the same
numbers. Two truths:
- the binned MI, the population value of the B x B equal-frequency histogram: the MI of the cell
  probabilities of the bivariate normal at its marginal quantiles (exact, from the normal CDF);
  an estimator is unbiased for this one at best;
- the continuous MI, -log(1 - rho^2) / 2, which the binned MI approaches as B grows.
For each K, B, rho and with or without Miller-Madow, `reps` independent data sets give the mean
estimate minus each truth (bias) and the standard deviation (spread). The last table asks what the
method needs: can MI tell an informative value (rho = 0.5) from an uninformative one (rho = 0),
i.e. the separation (mean at 0.5 - mean at 0) in units of the spread at 0.

Writes <out>/mi_estimator.md, renamed into place whole, and prints it. Exit status: 0 written,
2 bad input (an option), 6 --out cannot be written (a file, not a folder; read-only), 130
interrupted (Ctrl-C or SIGTERM, at any instant: one line).
"""
from __future__ import annotations

import math
import pathlib
import time

import jax
import numpy as np

from mjx_mips.analysis.mi_estimator import BINS, KS, RHOS, binned_truth, estimates, separation_table
from mjx_mips.commands.common import Parser, Refused, cannot_write, check_folder_out, fail, one_line_refusals, out_path, positive
from mjx_mips.experiment import interrupts


@one_line_refusals
def main(argv=None) -> int:
    p = Parser(description=__doc__.splitlines()[0])
    p.add_argument("--reps", type=positive, default=200, help="independent data sets per cell")
    p.add_argument("--out", type=out_path, default="results")
    a = p.parse_args(argv)
    if a.reps < 2:
        raise Refused(f"--reps={a.reps}: need at least 2 to measure a spread")
    out = pathlib.Path(a.out)
    check_folder_out(out)  # before the work: a bad --out is said at once
    t0 = time.time()
    truth = {(r, B): binned_truth(r, B) for r in RHOS for B in BINS}
    cont = {r: -0.5 * math.log(1 - r**2) for r in RHOS}
    stats = {}
    key = jax.random.PRNGKey(0)
    for K in KS:
        for B in BINS:
            if B > K // 2:
                continue
            for r in RHOS:
                for mm in (False, True):
                    key, sub = jax.random.split(key)
                    e = np.asarray(estimates(sub, r, K, B, mm, a.reps), np.float64)
                    stats[(K, B, r, mm)] = (e.mean(), e.std(ddof=1))
    lines = [
        "# The equal-frequency MI estimator, measured",
        "",
        f"Made by `python sweeps/mi_estimator.py --reps {a.reps}` on {time.strftime('%Y-%m-%d')} "
        f"({jax.devices()[0].device_kind}, {time.time() - t0:.0f} s). Data: (x, r) bivariate normal, "
        f"correlation rho, K samples, {a.reps} data sets per cell. Nats.",
        "",
        "Truths: binned MI (the population value of the B x B equal-frequency histogram) and the "
        "continuous MI -log(1 - rho^2)/2: " + "; ".join(
            f"rho {r}: continuous {cont[r]:.3f}, binned " + ", ".join(f"B={B} {truth[(r, B)]:.3f}" for B in BINS)
            for r in RHOS) + ".",
        "",
        "## Bias against the binned MI (mean estimate - truth) and spread (std), plug-in | Miller-Madow",
        "",
        "| K | B | rho=0: bias, std | rho=0.5: bias, std | rho=0.9: bias, std | (B-1)^2/(2K) |",
        "|---|---|---|---|---|---|",
    ]
    for K in KS:
        for B in BINS:
            if (K, B, 0.0, False) not in stats:
                continue
            cells = []
            for r in RHOS:
                pl, mmv = stats[(K, B, r, False)], stats[(K, B, r, True)]
                cells.append(f"{pl[0] - truth[(r, B)]:+.4f}, {pl[1]:.4f} \\| {mmv[0] - truth[(r, B)]:+.4f}, {mmv[1]:.4f}")
            lines.append(f"| {K} | {B} | " + " | ".join(cells) + f" | {(B - 1) ** 2 / (2 * K):.4f} |")
    lines += ["", "## Against the continuous MI (mean estimate - continuous MI), plug-in | Miller-Madow", "",
              "| K | B | rho=0.5 | rho=0.9 |", "|---|---|---|---|"]
    for K in KS:
        for B in BINS:
            if (K, B, 0.0, False) not in stats:
                continue
            cells = [f"{stats[(K, B, r, False)][0] - cont[r]:+.4f} \\| {stats[(K, B, r, True)][0] - cont[r]:+.4f}" for r in (0.5, 0.9)]
            lines.append(f"| {K} | {B} | " + " | ".join(cells) + " |")
    lines += separation_table(stats, 0.5, 0.0, auto=True) + separation_table(stats, 0.9, 0.5)
    from mjx_mips.experiment.store import atomic_write

    interrupts.check()  # a signal recorded during a lazy import: stop before writing anything
    try:
        atomic_write(out / "mi_estimator.md", ("\n".join(lines) + "\n").encode())
    except OSError as e:
        return fail(cannot_write(out, e, folder=True))
    print("\n".join(lines))
    return 0

