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

import pathlib
import sys
import time

import jax
import numpy as np

from mjx_mips import promp as pm
from mjx_mips.analysis.figure1 import CHOICES, METHODS, MIN_BATCH, loop, loop_row, one_shot, plot, std_profile
from mjx_mips.commands.common import (Parser, Refused, batch_size, cannot_write, check_folder_out, fail, one_line_refusals,
                                      out_path, positive, positive_float, prng_seed)
from mjx_mips.experiment import interrupts
from mjx_mips.mi import MISettings
from mjx_mips.task import record_at
from mjx_mips.tasks import synthetic


@one_line_refusals
def main(argv=None) -> int:
    p = Parser(description=__doc__.splitlines()[0])
    p.add_argument("--K", type=batch_size, default=500, help="trajectories of the one-shot data set")
    p.add_argument("--data-seed", type=prng_seed, default=1, help="the data set's key: PRNGKey(seed), 0 <= seed < 2**32")
    p.add_argument("--epsilon", type=positive_float, default=0.5, help="REPS KL bound")
    p.add_argument("--em-iters", type=positive, default=20, help="EM iterations of the one-shot fit")
    p.add_argument("--batch", type=batch_size, default=256,
                   help=f"samples per iteration of the loop (>= {MIN_BATCH}: the n_bins = 16 variant)")
    p.add_argument("--iterations", type=positive, default=40)
    p.add_argument("--seeds", type=positive, default=5)
    p.add_argument("--out", type=out_path, default="results")
    a = p.parse_args(argv)
    if a.K < 8:
        raise Refused(f"argument --K: {a.K} must be >= 8 (the one-shot fit's MI bins)")
    if a.batch < MIN_BATCH:
        raise Refused(f"argument --batch: {a.batch} must be >= {MIN_BATCH} (the third table's n_bins = 16 variant needs 2 samples a bin)")
    t0 = time.time()
    out = pathlib.Path(a.out)
    check_folder_out(out)  # before the work: a bad --out is said at once
    task = synthetic.TASK
    t_via = record_at(synthetic.VIA_PHASE, task.horizon)
    shot = one_shot(a.K, a.data_seed, a.epsilon, a.em_iters, MISettings())
    loops = {label: loop(name, kw, {}, a.batch, a.iterations, a.seeds, a.epsilon) for label, name, kw in METHODS}
    choices = {label: loop(name, kw, mi_kw, a.batch, a.iterations, a.seeds, a.epsilon) for label, name, kw, mi_kw in CHOICES}
    interrupts.check()  # a signal recorded during a lazy import: stop before writing anything
    try:
        plot(shot, loops, out / "figure1.png", t_via)
    except OSError as e:
        return fail(cannot_write(out, e, folder=True))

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
    lines += [loop_row(label, r, ref_loop) for label, r in loops.items()]
    lines += ["", "## How the variants read e_t (after the same loop)", ""] + head
    lines += [loop_row(label, r, ref_loop) for label, r in choices.items()]
    md = "\n".join(lines) + "\n"
    from mjx_mips.experiment.store import atomic_write

    try:
        atomic_write(out / "figure1.md", md.encode())
    except OSError as e:
        return fail(cannot_write(out, e, folder=True))
    print(md)
    return 0

