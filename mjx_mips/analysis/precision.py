"""What the numerical policy (mjx_mips.numerics) buys and costs: each part at the backend's default
matrix-product precision (TF32 on recent NVIDIA GPUs) against full float32, in time and in how far
its numbers move, and the search that exploded on a GPU run again at both.

    part_rows(task, K, repeats)                 -> one row per (part, precision): ms, and the deviation
                                                   from full float32 (and from float64 where an oracle exists)
    search_rows(task, method, K, iterations)    -> one row per precision: the run's sigma_trace and when
                                                   (if ever) it turned non-finite

On a CPU "default" and "highest" compute the same float32 products, so their deviation there is 0;
EMULATED ("tf32-emulated") rounds both operands of every product to TF32's 10-bit mantissa
(numerics.with_rounded_products) on any machine: what a GPU's default products compute, without
its time. In a search it applies to the update phase (the EM, the conditional, the relevance): the
rollout phase stays at the policy's, as the GPU failure of 2026-12-21 was the update's.
"""
from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from mjx_mips import numerics

PRECISIONS = ("default", "highest")
EMULATED = "tf32-emulated"
CHOICES = PRECISIONS + (EMULATED,)


def _traced(make, precision: str, part: str | None):
    """The function `make()` returns, traced with `part`'s products (every part's if None) at
    `precision`: one of CHOICES."""
    if precision == EMULATED:
        return jax.jit(numerics.with_rounded_products(make()))
    with numerics.products_at(precision, part=part):
        return make()


def _timed(fn, *args, repeats: int):
    """(the result of a first call, the median seconds of `repeats` more), each call waited for."""
    out = jax.block_until_ready(fn(*args))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t0)
    return out, float(np.median(times))


def _deviation(a, b) -> float:
    """max |a - b| over max |b|, over every leaf of two pytrees of arrays (0 where b is all zero)."""
    worst = 0.0
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
        x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
        scale = np.abs(y).max() if y.size else 0.0
        worst = max(worst, float(np.abs(x - y).max() / scale) if scale > 0 else 0.0)
    return worst


def _batch_of_one_iteration(task, K: int, method_name: str, params: dict):
    """A search's first rollout and the Batch its update sees. -> (search, state, W, rollout, batch)."""
    from mjx_mips.experiment.train import experiment, search_of
    from mjx_mips.search import batch_of, iteration_key

    exp = experiment(task.name, method_name, batch=K, iterations=1, params=params)
    search = search_of(exp, task)
    state = search.init()
    sampled = search.rollout_phase(state, iteration_key(jax.random.PRNGKey(0), 0), 0)
    batch = batch_of(sampled.rollout, sampled.W, exp.run.fit_to, exp.mi, search.method.needs_null)
    return exp, search, sampled, batch


def part_rows(task, K: int, repeats: int = 5, precisions=PRECISIONS) -> list[dict]:
    """Each part of one mi_em_cond iteration (memory=test) at K on `task`, traced at each of
    `precisions` (of CHOICES; that part alone, the others at the policy's): its median time, and the largest
    deviation of its outputs from the same part's at full float32 ("vs_highest", relative to the
    largest output) and, for the EM, from mjx_mips.oracles' float64 equations ("vs_float64").
    -> rows {part, precision, ms, vs_highest, vs_float64}."""
    from mjx_mips import em, oracles, reps, weighting
    from mjx_mips import promp as pm
    from mjx_mips.methods import remembered_relevance
    from mjx_mips.rollout import make_rollout

    exp, search, sampled, batch = _batch_of_one_iteration(task, K, "mi_em_cond", {"memory": "test"})
    method, state = search.method, sampled.state
    W = sampled.W
    bins = exp.mi.bins(K)
    d, _ = reps.reps_weights(batch.returns, 0.5, mask=batch.valid)
    delta = weighting.reward_weighted_delta(d, batch.Y.shape[1])
    fit = em.em_step(state.promp, batch.Y, delta)
    _, e_t = remembered_relevance(method.params, state.inner, batch)
    relevant = e_t >= method.params.threshold

    # each part as a fresh function (a new jit: traced under the precision of the call)
    parts = {
        "physics": lambda: make_rollout(task),  # the whole rollout: its physics and its trajectory maps
        "mi": lambda: jax.jit(lambda Y, R, v: (exp.mi.profile(Y, R, v), exp.mi.null(Y, R, v))),
        "reps": lambda: jax.jit(lambda R, v: reps.reps_weights(R, 0.5, mask=v)),
        "em": lambda: jax.jit(lambda p, Y, dl: em.em_step(p, Y, dl)),
        "conditional": lambda: jax.jit(lambda o, n, r: pm.keep_conditional(o, n, r, method.params.tol)),
        "update": lambda: search.update_phase,
    }
    inputs = {
        "physics": (W,),
        "mi": (batch.Y, batch.returns, batch.valid),
        "reps": (batch.returns, batch.valid),
        "em": (state.promp, batch.Y, delta),
        "conditional": (state.promp, fit, relevant),
        "update": (state, W, sampled.rollout),
    }
    # the float64 oracle inverts a (T D) x (T D) matrix per trajectory: compared on the first 128
    sub = (state.promp, batch.Y[:128], delta[:128])
    em_ref = oracles.em_step(*[np.asarray(x, np.float64) for x in (state.promp.mu_w, state.promp.Sigma_w, state.promp.Sigma_y,
                                                                    state.promp.phi, sub[1], sub[2])])
    rows = []
    for part, make in parts.items():
        outs = {}
        for precision in ("highest",) + tuple(p for p in precisions if p != "highest"):
            # "physics" covers the rollout's three programs: its own part and the trajectory maps
            scope = None if part in ("physics", "update") else part
            fn = _traced(make, precision, scope)
            with numerics.products_at(precision if precision != EMULATED else "highest", part=scope):
                out, seconds = _timed(fn, *inputs[part], repeats=repeats)
            outs[precision] = out
            row = {"part": part if part != "physics" else "physics+trajectories", "precision": precision, "ms": 1e3 * seconds,
                   "vs_highest": _deviation(out, outs["highest"]), "vs_float64": None}
            if part == "em":
                small = jax.block_until_ready(_traced(make, precision, "em")(*sub))
                row["vs_float64"] = _deviation((small.mu_w, small.Sigma_w), (em_ref[0], em_ref[1]))
            if part == "physics":
                row["vs_highest"] = _deviation((out.q_joints, out.ee), (outs["highest"].q_joints, outs["highest"].ee))
            if precision in precisions:
                rows.append(row)
    return rows


def search_rows(task, method: str, K: int, iterations: int, params: dict | None = None, seed: int = 0,
                precisions=PRECISIONS) -> list[dict]:
    """The search of `method` at K on `task` for `iterations`, traced entirely at each of
    `precisions` (EMULATED: the update phase's products rounded to TF32, the rollout's at the
    policy's). -> rows {precision, iterations_run, first_non_finite (iteration or None),
    sigma_trace_max, sigma_trace_last, success_last, cond_fallbacks (mi_em_cond), seconds}."""
    from mjx_mips.experiment.train import experiment, search_of, steps
    from mjx_mips.search import seed_keys

    rows = []
    for precision in precisions:
        with numerics.products_at(precision if precision != EMULATED else "highest"):
            exp = experiment(task.name, method, batch=K, iterations=iterations, seed=seed, params=params or {})
            search = search_of(exp, task)
            if precision == EMULATED:
                search = search._replace(update_phase=jax.jit(numerics.with_rounded_products(search.update_phase)))
            state, traces, bad, fallbacks, ran = search.init(), [], None, 0.0, 0
            t0 = time.perf_counter()
            last = {}
            for step in steps(search, state, seed_keys(seed), 0, iterations):
                m = jax.device_get(step.metrics)
                ran += 1
                traces.append(float(m["sigma_trace"]))
                fallbacks += float(m.get("cond_fallback", 0.0) > 0)
                last = m
                finite = all(np.all(np.isfinite(np.asarray(x))) for x in jax.tree.leaves(step.state.promp))
                if not finite or not np.isfinite(float(m["mean_traj_reward"])):
                    bad = step.iteration
                    break
            rows.append({"precision": precision, "iterations_run": ran, "first_non_finite": bad,
                         "sigma_trace_max": max(traces), "sigma_trace_last": traces[-1],
                         "success_last": float(last.get("success_rate", np.nan)), "cond_fallbacks": fallbacks,
                         "seconds": time.perf_counter() - t0})
    return rows


def device_line() -> str:
    """The device the numbers were made on, in words."""
    from mjx_mips.backend import versions

    v = versions()
    return f"{v['device']}, JAX {v['jax']}, jaxlib {v['jaxlib']}, mujoco {v['mujoco']}, mujoco-mjx {v['mujoco_mjx']}"


def markdown(part: list[dict], search: list[dict], header: str) -> str:
    """The two tables as a results page."""
    fmt = lambda x: "-" if x is None else (f"{x:.2e}" if isinstance(x, float) else str(x))  # noqa: E731
    lines = [header, "", "## Each part, alone at each precision (the others at the policy's)", "",
             "| task | part | precision | ms | max deviation from full float32 (relative) | from float64 |", "|---|---|---|---|---|---|"]
    for r in part:
        lines.append(f"| {r['task']} | {r['part']} | {r['precision']} | {r['ms']:.2f} | {fmt(r['vs_highest'])} | {fmt(r['vs_float64'])} |")
    lines += ["", "## The whole search at each precision", "",
              "| task | method | K | precision | iterations run | first non-finite | sigma_trace max / last | samples' success at the end | conditional fallbacks | s |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for r in search:
        lines.append(f"| {r['task']} | {r['method']} | {r['K']} | {r['precision']} | {r['iterations_run']} | {fmt(r['first_non_finite'])} | "
                     f"{r['sigma_trace_max']:.4g} / {r['sigma_trace_last']:.4g} | {r['success_last']:.2f} | {r['cond_fallbacks']:.0f} | {r['seconds']:.1f} |")
    return "\n".join(lines) + "\n"
