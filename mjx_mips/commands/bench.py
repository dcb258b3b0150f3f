"""Benchmarks: batched MJX rollouts against mujoco.rollout, one policy-search iteration by phase,
and the EM update against the printed equations in float64 NumPy.

    python sweeps/bench.py                                   # viapoint, reach7, hole, hole_insert; K up to 65536
    python sweeps/bench.py --tasks viapoint --K 1024,4096 --cpu-K 1024 --out /tmp/bench

The default tasks are the three arms and hole_insert, the redesigned slot task (the other planar
tasks simulate the same arm as viapoint). Appends one record per measurement to <out>/benchmarks.json (also, as it goes, to
benchmarks.json.partial, which survives a kill) and prints a table; `python sweeps/bench_report.py`
turns the records into results/benchmarks.md and the log-log plot. Every record names the card,
the date, the command and the jax, jaxlib, mujoco and mujoco-mjx versions. Times are medians over
--repeats calls after a first call, which compiles and is reported as compile_s.

benchmarks.json is renamed into place whole (a kill leaves the old list or the new one); the
.partial log grows by one JSON line per record (a kill may tear its last line: drop it when
reading). Exit status: 0 done, 2 bad input (an option; a benchmarks.json that is not a JSON list),
6 --out cannot be written (a file, not a folder; read-only), 130 interrupted (Ctrl-C or SIGTERM,
at any instant: one line; the records so far are in the .partial log).
"""
from __future__ import annotations

from mjx_mips.experiment import interrupts  # the standard library only


import argparse
import json
import os
import pathlib
import statistics
import sys
import time

import jax
import numpy as np

from mjx_mips import backend
from mjx_mips.commands.common import BAD_INPUT, CANNOT_WRITE, Refused, fail
from mjx_mips.commands.bench_report import add_records, read_records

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
    from mjx_mips.methods import make_method
    from mjx_mips.experiment.train import steps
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


def _parse_ints(name: str, text: str) -> list[int]:
    try:
        values = [int(k) for k in text.split(",") if k]
    except ValueError:
        values = []
    if not values or min(values) < 1:
        raise Refused(f"{name}={text!r}: must be comma-separated positive integers", BAD_INPUT)
    return values


def append_line(path: pathlib.Path, rec: dict) -> None:
    """One record as a JSON line at the end of the .partial log. A line a kill tore (no newline
    at the end of the file) is left as it is and this record starts a line of its own."""
    with open(path, "a+b") as f:
        torn = False
        if f.seek(0, os.SEEK_END) > 0:
            f.seek(-1, os.SEEK_END)
            torn = f.read(1) != b"\n"
        f.write((b"\n" if torn else b"") + (json.dumps(rec) + "\n").encode())


def main(argv=None) -> int:
    from mjx_mips.tasks import get_task, task_names

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    physics = [n for n in task_names() if get_task(n).physics]
    p.add_argument("--tasks", default=",".join(DEFAULT_TASKS), help=f"physics tasks: {', '.join(physics)}")
    p.add_argument("--K", default="1024,4096,16384,65536", help="batch sizes of the MJX rollout sweep")
    p.add_argument("--cpu-K", type=int, default=4096, help="batch of the mujoco.rollout baseline")
    p.add_argument("--iter-K", type=int, default=4096, help="batch of the iteration and EM benchmarks")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--chunk", type=int, default=None, help="rollout chunk size (bounds memory)")
    p.add_argument("--method", default="mi_em")
    p.add_argument("--skip", default="", help="comma-separated parts to skip: mjx,cpu,iteration,fused,em")
    p.add_argument("--out", default="results")
    a = p.parse_args(argv)
    names = [t for t in a.tasks.split(",") if t]
    for n in names:
        if n not in physics:
            print(f"error: --tasks: {n!r} is not a physics task; choose from {', '.join(physics)}", file=sys.stderr)
            return 2
    skip = set(a.skip.split(",")) - {""}
    out = pathlib.Path(a.out)
    try:
        Ks = _parse_ints("--K", a.K)
        read_records(out / "benchmarks.json")  # one that is not a list of records: said before the work
    except Refused as e:
        return fail(e)
    interrupts.check()  # a signal recorded during a lazy import: stop before writing anything
    try:
        out.mkdir(parents=True, exist_ok=True)  # before the work: a bad --out is said at once
    except OSError as e:
        return fail(cannot_write(out, e))
    try:
        return measure(a, argv, names, Ks, skip, out)
    except Refused as e:  # a file that could not be written
        return fail(e)


def measure(a, argv, names: list[str], Ks: list[int], skip: set[str], out: pathlib.Path) -> int:
    """The benchmarks main asked for, their records added to <out>/benchmarks.json, the table
    printed. Raises Refused (a file that cannot be written: status 6)."""
    from mjx_mips.tasks import get_task

    date = time.strftime("%Y-%m-%d %H:%M")
    versions = backend.versions()
    nthread = os.cpu_count() or 1
    command = ("python sweeps/bench.py " + " ".join(argv if argv is not None else sys.argv[1:])).strip()
    records, table = [], []

    def emit(rec: dict) -> None:
        rec = {"device": versions["device"], "date": date, "command": command, "versions": versions} | rec
        records.append(rec)
        interrupts.check()  # a signal recorded during a lazy import (mujoco's): stop before writing
        try:
            append_line(out / "benchmarks.json.partial", rec)  # survives a kill mid-run
        except OSError as e:
            raise cannot_write(out, e) from None

    for name in names:
        task = get_task(name)
        T = task.horizon
        cpu = None
        if "cpu" not in skip:
            cpu = bench_cpu(task, a.cpu_K, nthread)
            emit({"task": name, "K": a.cpu_K, "T": T, "impl": f"mujoco.rollout ({nthread} threads)",
                  "steps_per_s": cpu["steps_per_s"], "substeps": task.substeps})
            table.append((name, a.cpu_K, "mujoco.rollout", cpu["steps_per_s"], None, None, None))
        if "mjx" not in skip:
            for K in Ks:
                r = bench_mjx(task, K, a.repeats, a.chunk)
                ratio = r["steps_per_s"] / cpu["steps_per_s"] if cpu else None
                emit({"task": name, "K": K, "T": T, "impl": "mjx", "steps_per_s": r["steps_per_s"],
                      "cpu_rollout_steps_per_s": cpu["steps_per_s"] if cpu else None, "ratio": ratio,
                      "compile_s": r["compile_s"], "rollout_ms": 1e3 * r["seconds"], "substeps": task.substeps,
                      "peak_bytes": peak_memory_bytes()})
                table.append((name, K, "mjx", r["steps_per_s"], ratio, r["compile_s"], 1e3 * r["seconds"]))
        if "iteration" not in skip:
            r = bench_iteration(task, a.iter_K, a.repeats, a.method, fused="fused" not in skip)
            emit({"task": name, "K": a.iter_K, "T": T, "impl": f"iteration ({a.method})", **r,
                  "peak_bytes": peak_memory_bytes()})
            table.append((name, a.iter_K, f"iteration {a.method}", None, None, r["compile_s"], r["iteration_ms"]))
            if "fused_iteration_ms" in r:
                table.append((name, a.iter_K, "  fused, one program", None, None, r["fused_compile_s"], r["fused_iteration_ms"]))
        if "em" not in skip:
            r = bench_em(task, a.iter_K, a.repeats)
            emit({"task": name, "K": a.iter_K, "T": T, "impl": "em_step",
                  "iteration_ms": r["jax_ms"]["trajectory"], "em_ms": r["jax_ms"],
                  "numpy_float64_ms": r["numpy_ms"], "ratio": r["numpy_ms"] / r["jax_ms"]["trajectory"],
                  "mu_rel_err_vs_numpy": r["mu_rel_err"], "peak_bytes": peak_memory_bytes()})
            table.append((name, a.iter_K, "em_step vs numpy f64", None, r["numpy_ms"] / r["jax_ms"]["trajectory"],
                          None, r["jax_ms"]["trajectory"]))

    interrupts.check()
    try:
        add_records(out / "benchmarks.json", records)
        (out / "benchmarks.json.partial").unlink(missing_ok=True)
    except OSError as e:
        raise cannot_write(out, e) from None
    print(f"\n{versions['device']}, {date}, {nthread} host threads, jax {versions['jax']}, mujoco-mjx {versions['mujoco_mjx']}")
    print(f"{'task':16s} {'K':>6s} {'impl':24s} {'steps/s':>10s} {'ratio':>8s} {'compile s':>9s} {'ms':>9s}")
    for name, K, impl, sps, ratio, comp, ms in table:
        f = lambda x, fmt: format(x, fmt) if x is not None else "-"  # noqa: E731
        print(f"{name:16s} {K:6d} {impl:24s} {f(sps, '10.3g'):>10s} {f(ratio, '8.1f'):>8s} {f(comp, '9.1f'):>9s} {f(ms, '9.2f'):>9s}")
    return 0


def cannot_write(out: pathlib.Path, e: OSError) -> Refused:
    return Refused(f"cannot write into --out={out}: {e.strerror or e}", CANNOT_WRITE)

