"""Benchmarks of the rollout engine and of one search iteration (`python sweeps/bench.py`), and
their report (`python sweeps/bench_report.py`; results/benchmarks.md).

Measuring: `bench_mjx` (batched MJX rollouts, steps/s), `bench_cpu` (mujoco.rollout over the same
controls, the CPU reference), `bench_iteration` (one policy-search iteration by phase), `bench_em`
(the EM update against the printed equations in float64, mjx_mips.oracles); each returns one
record (a dict). Reporting: the tables of a list of records (`report`) and the steps/s plot.
"""
from __future__ import annotations

import pathlib
import statistics
import time
from collections import defaultdict

import jax
import numpy as np

from mjx_mips import backend

DEFAULT_TASKS = ("viapoint", "reach7", "hole", "hole_insert")


def peak_memory_bytes() -> int | None:
    stats = jax.devices()[0].memory_stats() or {}
    return stats.get("peak_bytes_in_use")


def timed(fn, *args, repeats: int) -> tuple[float, float]:
    """(first-call seconds, median seconds of `repeats` further calls); results blocked on."""
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    first = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t0)
    return first, statistics.median(times)


def physics_steps(task, K: int) -> int:
    """Physics steps of K rollouts: (T - 1) control steps of `substeps` each, per world."""
    return K * (task.horizon - 1) * task.substeps


def sample_weights(task, K: int, seed: int = 0):
    from mjx_mips.promp import sample_weights as sample

    return sample(task.init_promp(), jax.random.PRNGKey(seed), K)


def bench_mjx(task, K: int, repeats: int, chunk: int | None) -> dict:
    """K rollouts as the search runs them (make_rollout: three programs, the physics shared)."""
    from mjx_mips.rollout import make_rollout

    W = sample_weights(task, K)
    first, t = timed(make_rollout(task, chunk_size=chunk), W, repeats=repeats)
    return {"compile_s": first - t, "seconds": t, "steps_per_s": physics_steps(task, K) / t}


def cpu_controls(task, W) -> tuple[np.ndarray, np.ndarray]:
    """The MJX engine's initial states and per-physics-step controls, for mujoco.rollout.

    -> (initial_state [K, nstate], control [K, (T-1) * substeps, nu]), float64.
    """
    import mujoco

    from mjx_mips.promp import trajectories
    from mjx_mips.rollout import check_model, controls

    m = task.load_model()
    layout = check_model(task, m)
    phi, dphi = task.basis()
    q_des, qd_des = trajectories(W, phi), trajectories(W, dphi)
    ctrl = np.asarray(controls(q_des, qd_des, layout), np.float64)[:, 1:]  # [K, T-1, nu]
    ctrl = np.repeat(ctrl, task.substeps, axis=1)
    d = mujoco.MjData(m)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    states = []
    for q0 in np.asarray(q_des[:, 0], np.float64):
        mujoco.mj_resetData(m, d)
        d.qpos[list(layout.qpos_adr)] = q0
        state = np.empty(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, d, state, spec)
        states.append(state)
    return np.stack(states), ctrl


def bench_cpu(task, K: int, nthread: int) -> dict:
    """mujoco.rollout with one MjData per thread, on the MJX engine's controls."""
    import mujoco
    from mujoco import rollout

    m = task.load_model()
    W = sample_weights(task, K)
    state0, ctrl = cpu_controls(task, W)
    datas = [mujoco.MjData(m) for _ in range(nthread)]
    with rollout.Rollout(nthread=nthread) as r:
        r.rollout(m, datas, state0[:8], ctrl[:8])  # warm the thread pool
        t0 = time.perf_counter()
        r.rollout(m, datas, state0, ctrl)
        t = time.perf_counter() - t0
    return {"seconds": t, "steps_per_s": physics_steps(task, K) / t, "nthread": nthread}


def bench_iteration(task, K: int, repeats: int, method: str, fused: bool = True) -> dict:
    """One policy-search iteration at K as the runner runs it (rollout phase: sample, one
    simulation of the K samples plus the mean, score; update phase: MI, REPS, EM), and the same
    iteration compiled as one program."""
    from mjx_mips.experiment.train import steps
    from mjx_mips.methods import make_method
    from mjx_mips.search import iteration_key, make_search

    search = make_search(task, make_method(method, K, task.n_weights))
    state = search.init()
    key = iteration_key(jax.random.PRNGKey(0), 0)
    first_rollout, rollout_s = timed(search.rollout_phase, state, key, repeats=repeats)
    W, ro, _, _ = search.rollout_phase(state, key)
    update = search.update_phase
    first_update, update_s = timed(update, state, W, ro, repeats=repeats)

    def runner_iteration(state, key):  # the runner's iteration: train.steps, both phases waited for
        return next(steps(search, state, key, 0, 1))

    _, iteration_s = timed(runner_iteration, state, key, repeats=repeats)
    out = {
        "compile_s": (first_rollout - rollout_s) + (first_update - update_s),
        "iteration_ms": 1e3 * iteration_s,
        "phases_ms": {"rollout_ms": 1e3 * rollout_s, "update_ms": 1e3 * update_s},
    }
    if fused:
        t0 = time.perf_counter()
        fused_c = backend.jit(search.iteration).lower(state, key).compile()
        out["fused_compile_s"] = time.perf_counter() - t0
        out["fused_iteration_ms"] = 1e3 * timed(fused_c, state, key, repeats=repeats)[1]
    return out


def bench_em(task, K: int, repeats: int) -> dict:
    """em_step (both E-steps) at K against mjx_mips.oracles (the printed equations, float64)."""
    from mjx_mips import em, oracles, reps, weighting
    from mjx_mips.mi import auto_n_bins
    from mjx_mips.rollout import make_rollout

    W = sample_weights(task, K)
    ro = make_rollout(task)(W)
    promp = task.init_promp()
    d, _ = reps.reps_weights(ro.returns, 0.5, mask=ro.finite)
    delta = weighting.mi_weights(ro.q_des, ro.returns, d, auto_n_bins(K), mask=ro.finite)
    step = jax.jit(em.em_step, static_argnames=("estep",))
    jax_t = {e: timed(step, promp, ro.q_des, delta, e, repeats=repeats)[1] for e in ("trajectory", "weighted")}
    args = [np.asarray(x, np.float64) for x in (promp.mu_w, promp.Sigma_w, promp.Sigma_y, promp.phi, ro.q_des, delta)]
    t0 = time.perf_counter()
    mu_ref, _, _ = oracles.em_step(*args)
    np_t = time.perf_counter() - t0
    mu_jax = np.asarray(step(promp, ro.q_des, delta, "trajectory").mu_w)
    rel_err = float(np.linalg.norm(mu_jax - mu_ref) / np.linalg.norm(mu_ref))
    return {"jax_ms": {e: 1e3 * t for e, t in jax_t.items()}, "numpy_ms": 1e3 * np_t, "mu_rel_err": rel_err}


def _g(x, fmt=".3g") -> str:
    return "-" if x is None else format(x, fmt)


def rollout_table(recs: list[dict]) -> str:
    lines = [
        "| task | K | T x substeps | MJX steps/s | compile s | rollout ms | mujoco.rollout steps/s (host threads, K) | ratio | peak GiB |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    cpu = {r["task"]: r for r in recs if r["impl"].startswith("mujoco.rollout")}
    for r in sorted((r for r in recs if r["impl"] == "mjx"), key=lambda r: (r["task"], r["K"])):
        c = cpu.get(r["task"])
        cpu_cell = f"{_g(c['steps_per_s'])} ({c['impl'].split('(')[1].rstrip(')')}, K={c['K']})" if c else "-"
        peak = r.get("peak_bytes")
        lines.append(
            f"| {r['task']} | {r['K']} | {r['T'] - 1} x {r.get('substeps', '?')} | {_g(r['steps_per_s'])} | "
            f"{_g(r['compile_s'], '.1f')} | {_g(r.get('rollout_ms'), '.1f')} | {cpu_cell} | {_g(r['ratio'], '.1f')} | "
            f"{_g(peak / 2**30 if peak else None, '.2f')} |"
        )
    return "\n".join(lines) + "\n"


def iteration_table(recs: list[dict]) -> str:
    lines = ["| task | K | method | iteration ms (as the runner runs it) | rollout phase ms (K + 1 rows) | update phase ms | "
             "compile s | one fused program: ms | its compile s |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in recs:
        if r["impl"].startswith("iteration"):
            p = r.get("phases_ms", {})
            lines.append(
                f"| {r['task']} | {r['K']} | {r['impl'][11:-1]} | {_g(r['iteration_ms'], '.2f')} | {_g(p.get('rollout_ms'), '.2f')} | "
                f"{_g(p.get('update_ms'), '.2f')} | {_g(r.get('compile_s'), '.1f')} | {_g(r.get('fused_iteration_ms'), '.2f')} | "
                f"{_g(r.get('fused_compile_s'), '.1f')} |"
            )
    return "\n".join(lines) + "\n"


def em_table(recs: list[dict]) -> str:
    lines = ["| task | K | T | em_step ms (trajectory) | em_step ms (weighted) | NumPy float64 ms (printed eqs) | speed-up | rel. error of mu_w |",
             "|---|---|---|---|---|---|---|---|"]
    for r in recs:
        if r["impl"] == "em_step":
            lines.append(
                f"| {r['task']} | {r['K']} | {r['T']} | {_g(r['em_ms']['trajectory'], '.2f')} | {_g(r['em_ms']['weighted'], '.2f')} | "
                f"{_g(r['numpy_float64_ms'], '.1f')} | {_g(r['ratio'], '.3g')}x | {_g(r['mu_rel_err_vs_numpy'], '.1e')} |"
            )
    return "\n".join(lines) + "\n"


def default_run_table(recs: list[dict]) -> str:
    lines = ["| command | cache | wall s (start-up included) | compile s | iterations s | median ms / iteration |",
             "|---|---|---|---|---|---|"]
    for r in recs:
        if r["impl"].startswith("default run"):
            lines.append(f"| `{r['command']}` | {r['impl'].split(', ')[1]} | {_g(r['wall_s'], '.1f')} | {_g(r['compile_s'], '.1f')} | "
                         f"{_g(r['loop_s'], '.1f')} | {_g(r['median_iteration_ms'], '.1f')} |")
    return "\n".join(lines) + "\n"


# The performance targets (one H100): (what, task, how to read it off the records, target, unit).
def _mjx(recs, task, K=65536):
    return next((r for r in recs if r["impl"] == "mjx" and r["task"] == task and r["K"] == K), None)


def _iteration(recs, task, K=4096):
    return next((r for r in recs if r["impl"].startswith("iteration") and r["task"] == task and r["K"] == K), None)


def _default(recs, which):
    return next((r for r in recs if r["impl"] == f"default run, {which} cache"), None)


TARGETS = (
    ("reach7 physics steps/s, K = 65536", lambda R: (_mjx(R, "reach7") or {}).get("steps_per_s"), ">= 2.5e8", ".3g"),
    ("reach7 vs mujoco.rollout on all host threads", lambda R: (_mjx(R, "reach7") or {}).get("ratio"), ">= 100x", ".1f"),
    ("planar 5-link (viapoint) physics steps/s, K = 65536", lambda R: (_mjx(R, "viapoint") or {}).get("steps_per_s"), ">= 4e8", ".3g"),
    ("hole vs mujoco.rollout on all host threads", lambda R: (_mjx(R, "hole") or {}).get("ratio"), ">= 10x", ".1f"),
    ("one iteration, reach7, K = 4096 (ms)", lambda R: (_iteration(R, "reach7") or {}).get("iteration_ms"), "<= 15", ".1f"),
    ("one iteration, viapoint, K = 4096 (ms)", lambda R: (_iteration(R, "viapoint") or {}).get("iteration_ms"), "<= 15", ".1f"),
    ("default run, cold cache, start to exit (s)", lambda R: (_default(R, "cold") or {}).get("wall_s"), "<= 20", ".1f"),
    ("default run, warm cache, start to exit (s)", lambda R: (_default(R, "warm") or {}).get("wall_s"), "<= 10", ".1f"),
)


def targets_table(recs: list[dict]) -> str:
    lines = ["| target | goal | measured |", "|---|---|---|"]
    for what, read, goal, fmt in TARGETS:
        v = read(recs)
        lines.append(f"| {what} | {goal} | {'not measured' if v is None else format(v, fmt)} |")
    return "\n".join(lines) + "\n"


def _section(title: str, table: str) -> str:
    """A section of the report, or one line saying the records hold none of it."""
    if table.count("\n") <= 2:  # the header rows only
        return f"\n## {title}\n\nNot measured in these records.\n"
    return f"\n## {title}\n\n{table}"


def plot(recs: list[dict], path: pathlib.Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    by_task = defaultdict(list)
    for r in recs:
        if r["impl"] == "mjx":
            by_task[r["task"]].append((r["K"], r["steps_per_s"]))
    for i, (task, pts) in enumerate(sorted(by_task.items())):
        pts.sort()
        line, = ax.loglog(*zip(*pts), "o-", label=f"{task} MJX")
        cpu = [r for r in recs if r["task"] == task and r["impl"].startswith("mujoco.rollout")]
        if cpu:
            ax.axhline(cpu[0]["steps_per_s"], color=line.get_color(), ls="--", lw=1,
                       label=f"{task} {cpu[0]['impl']}")
    ax.set_xlabel("K (parallel rollouts)")
    ax.set_ylabel("physics steps / s")
    ax.grid(which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    from mjx_mips.experiment.store import atomic_savefig

    try:
        atomic_savefig(fig, path, dpi=110)  # a kill leaves the old picture or the new one
    finally:
        plt.close(fig)


def report(recs: list[dict], extra: str = "") -> str:
    devices = sorted({r["device"] for r in recs})
    dates = sorted({r["date"] for r in recs})
    commands = sorted({r.get("command", "") for r in recs})
    stacks = sorted({", ".join(f"{k} {v}" for k, v in r["versions"].items() if k in ("jax", "jaxlib", "mujoco", "mujoco_mjx", "warp_lang") and v)
                     for r in recs if r.get("versions")})
    head = (
        "# Benchmarks\n\n"
        f"Device: {', '.join(devices)}. Date: {', '.join(dates)}. Software: {'; '.join(stacks) or 'not recorded'}. Made by: "
        + "; ".join(f"`{c}`" for c in commands)
        + " (records in `benchmarks.json`; this page by `python sweeps/bench_report.py`).\n\n"
        "Steps are physics steps (K x (T - 1) x substeps per rollout batch). Times are medians of "
        "repeated calls after a warm-up; compile_s is the ahead-of-time compile.\n\n"
    )
    return (
        head
        + "## Targets\n\n" + targets_table(recs)
        + "\n## Batched MJX rollouts against mujoco.rollout\n\n![steps/s](benchmarks.png)\n\n"
        + rollout_table(recs)
        + _section("One policy-search iteration, by phase", iteration_table(recs))
        + _section("EM update against the printed equations in float64 NumPy", em_table(recs))
        + _section("The main job, start to exit (`sweeps/bench_default_run.py`)", default_run_table(recs))
        + extra
    )
