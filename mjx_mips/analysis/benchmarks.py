"""Benchmarks of the rollout engine and of one search iteration (`python sweeps/bench.py`), and
their report (`python sweeps/bench_report.py`; results/benchmarks.md).

Measuring: `bench_mjx` (batched rollouts, steps/s, with either physics: MJX's JAX implementation
or MuJoCo Warp), `bench_cpu` (mujoco.rollout over the same controls, the CPU reference),
`bench_iteration` (one policy-search iteration by phase), `bench_seeds` (the seed-iterations per
second of a program of S seeds), `bench_em` (the EM update against the printed equations in
float64, mjx_mips.oracles); each returns one record (a dict). Reporting: the tables of a list of
records (`report`) and the steps/s plot. A record's `physics` is "jax" or "warp" (records made
before physics=warp existed have none: "jax").
"""
from __future__ import annotations

import contextlib
import pathlib
import statistics
import time
from collections import defaultdict

import jax
import numpy as np

from mjx_mips import backend

DEFAULT_TASKS = ("viapoint", "reach7", "hole", "hole_insert")
# a rollout record's impl by its physics: the two simulations a run can use (mjx_mips.rollout.PHYSICS)
# and, for comparison alone, MJX's own route to MuJoCo Warp (mujoco.mjx.put_model(m, impl="warp"))
ROLLOUT_IMPL = {"jax": "mjx", "warp": "mujoco_warp", "mjx-warp": "mjx impl=warp"}


def physics_of(rec: dict) -> str:
    """The physics a record was measured with ("jax" for records older than physics=warp)."""
    return rec.get("physics", "jax")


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


def bench_mjx(task, K: int, repeats: int, chunk: int | None, physics: str = "jax") -> dict:
    """K rollouts as the search runs them (make_rollout: three programs, the physics shared), with
    `physics` (mjx_mips.rollout.PHYSICS). compile_s: the first call's extra time (tracing and
    XLA's compilation; for warp also Warp's kernels where its kernel cache lacks them, and the
    capture of the episode's CUDA graph)."""
    from mjx_mips.rollout import make_rollout

    W = sample_weights(task, K)
    first, t = timed(make_rollout(task, chunk_size=chunk, physics=physics), W, repeats=repeats)
    return {"compile_s": first - t, "seconds": t, "steps_per_s": physics_steps(task, K) / t}


# MJX's stages as its modules name them (mujoco.mjx._src.<module>.<function>): the profile's rows.
# MJX marks only forward's own steps with named scopes (fwd_position, ...); these functions are
# looked up on their modules at each call, so wrapping them there while a program is traced puts
# their names on the operations they emit (op_name metadata) without changing a computation.
MJX_STAGES = {
    "smooth": ("kinematics", "com_pos", "camlight", "tendon", "crb", "tendon_armature", "factor_m", "transmission",
               "com_vel", "rne", "tendon_bias", "solve_m"),
    "collision_driver": ("collision",), "constraint": ("make_constraint",), "passive": ("passive",),
    "support": ("xfrc_accumulate",), "sensor": ("sensor_pos", "sensor_vel", "sensor_acc"),
    "derivative": ("deriv_smooth_vel",), "solver": ("solve",), "forward": ("_advance",),
}
FORWARD_SCOPES = ("fwd_position", "fwd_velocity", "fwd_actuation", "fwd_acceleration", "implicit", "euler", "rungekutta4")


@contextlib.contextmanager
def _stage_scopes():
    """MJX_STAGES wrapped in jax.named_scope("mjx_stage:<name>") on their modules, restored on leaving."""
    import importlib

    saved = []
    try:
        for module_name, names in MJX_STAGES.items():
            module = importlib.import_module(f"mujoco.mjx._src.{module_name}")
            for name in names:
                fn = getattr(module, name)

                def scoped(*args, _fn=fn, _name=name, **kwargs):
                    with jax.named_scope(f"mjx_stage:{_name}"):
                        return _fn(*args, **kwargs)

                saved.append((module, name, fn))
                setattr(module, name, scoped)
        yield
    finally:
        for module, name, fn in reversed(saved):
            setattr(module, name, fn)


def _stage_of(op_name: str) -> str:
    """The MJX stage an operation belongs to, by its op_name: its innermost mjx_stage scope, else
    forward's innermost own scope (what forward does between the stages: the implicit
    integrator's factorisation, the sums of forces), else "other" (the loops, the records)."""
    import re

    stages = re.findall(r"mjx_stage:(\w+)", op_name)
    if stages:
        return stages[-1]
    own = [part for part in op_name.split("/") if part in FORWARD_SCOPES]
    return f"{own[-1]} (rest)" if own else "other"


def step_profile(task, K: int, steps: int = 20) -> dict:
    """Where one physics step of task's model goes at K worlds: `steps` vmapped mjx.step in one
    program (the model put on the device as a rollout puts it: mjx_mips.unused_physics.lean),
    timed, then profiled (jax.profiler) with each operation's time given to its MJX stage
    (`_stage_of`). -> {"us_per_world_step": the unprofiled time, "shares": {stage: fraction of
    the profiled operations' time}, largest first}. On a CPU the operations are XLA's thunks; on a
    GPU its kernels, named after their fusions."""
    import glob
    import re
    import tempfile

    from mjx_mips.unused_physics import lean

    mjx = backend.mjx()
    model = mjx.put_model(lean(task.load_model()))
    data = jax.vmap(lambda _: mjx.make_data(model))(jax.numpy.arange(K))
    with _stage_scopes():
        step = jax.vmap(mjx.step, in_axes=(None, 0))
        program = backend.jit(lambda d: jax.lax.scan(lambda d, _: (step(model, d), None), d, None, length=steps)[0])
        compiled = program.lower(data).compile()
    _, seconds = timed(compiled, data, repeats=3)
    names = {}
    for line in compiled.as_text().splitlines():
        found = re.match(r"\s*(?:ROOT )?%?([\w.\-]+) = (?:\(.*?\)|\S+) ([\w\-]+)\(.*?op_name=\"([^\"]*)\"", line)
        if found and found[2] not in ("while", "conditional", "call"):  # these enclose the operations they run
            names[found[1]] = names[found[1].replace(".", "_")] = found[3]
    totals = defaultdict(float)
    with tempfile.TemporaryDirectory() as trace:
        jax.profiler.start_trace(trace)
        jax.block_until_ready(compiled(data))
        jax.profiler.stop_trace()
        profile = jax.profiler.ProfileData.from_file(glob.glob(f"{trace}/**/*.xplane.pb", recursive=True)[0])
        for plane in profile.planes:
            for line in plane.lines:
                for event in line.events:
                    if event.name in names:
                        totals[_stage_of(names[event.name])] += event.duration_ns
    whole = sum(totals.values()) or 1.0
    shares = dict(sorted(((k, v / whole) for k, v in totals.items()), key=lambda kv: -kv[1]))
    return {"us_per_world_step": 1e6 * seconds / (steps * K), "shares": shares}


def bench_mjx_warp_impl(task, K: int, repeats: int) -> dict:
    """K rollouts through MJX's own MuJoCo Warp route, mujoco.mjx.put_model(m, impl="warp"): the
    rollout's controls and initial states, and the same loops as rollout._simulate (a scan over
    control steps of a scan over substeps of the vmapped mjx.step), recording the positions and
    the end effector; MJX calls MuJoCo Warp once per physics step from inside XLA's loop, where
    physics=warp runs the whole episode as one call. For the comparison of the two routes
    alone (bench.py --physics mjx-warp). Needs warp-lang imported before mujoco.mjx is (MJX
    decides at its import whether its route exists; backend.mjx() hides warp otherwise): the
    command starts Warp first. -> as bench_mjx, and "ee_zero": whether every recorded site
    position is exactly zero (what MJX 3.17's route gave on two arms on an H100, 2026-12-14)."""
    from mjx_mips.promp import trajectories
    from mjx_mips.rollout import check_model, controls
    from mjx_mips.unused_physics import constraint_rows_possible, contacts_possible, lean
    from mjx_mips.validation import ConfigError

    mjx = backend.mjx()
    from mujoco.mjx import warp as mjx_warp  # MJX's record of whether it found warp-lang at its import

    if not mjx_warp.WARP_INSTALLED:
        raise ConfigError("physics", "mjx-warp", "MJX's impl='warp' needs warp-lang imported before mujoco.mjx, which this "
                          "process imported without it: run python sweeps/bench.py --physics mjx-warp, which starts Warp first")
    m = task.load_model()
    layout = check_model(task, m)
    model = mjx.put_model(lean(m), impl="warp")
    sizes = {"naconmax": None if contacts_possible(m) else 0, "njmax": None if constraint_rows_possible(m) else 1}
    data = mjx.make_data(lean(m), impl="warp", **{k: v for k, v in sizes.items() if v is not None})
    phi, dphi = task.basis()
    W = sample_weights(task, K)
    q_des, qd_des = trajectories(W, phi), trajectories(W, dphi)
    ctrl = jax.numpy.swapaxes(controls(q_des, qd_des, layout)[:, 1:], 0, 1)  # [T - 1, K, nu]
    qadr = jax.numpy.asarray(layout.qpos_adr)
    step = jax.vmap(mjx.step, in_axes=(None, 0))

    def run(q0, ctrl):
        d = jax.vmap(lambda q: data.replace(qpos=data.qpos.at[qadr].set(q)))(q0)

        def control_step(d, u):
            d, _ = jax.lax.scan(lambda d, _: (step(model, d), None), d.replace(ctrl=u), None, length=task.substeps)
            return d, (d.qpos, d.site_xpos[:, layout.site])

        return jax.lax.scan(control_step, d, ctrl)[1]

    program = jax.jit(run)
    first, t = timed(program, q_des[:, 0], ctrl, repeats=repeats)
    _, ee = program(q_des[:, 0], ctrl)
    return {"compile_s": first - t, "seconds": t, "steps_per_s": physics_steps(task, K) / t,
            "ee_zero": bool(np.all(np.asarray(ee) == 0))}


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


def bench_iteration(task, K: int, repeats: int, method: str, fused: bool = True, physics: str = "jax") -> dict:
    """One policy-search iteration at K as the runner runs it (rollout phase: sample, one
    simulation of the K samples plus the mean, score; update phase: MI, REPS, EM), and the same
    iteration compiled as one program."""
    from mjx_mips.experiment.train import steps
    from mjx_mips.methods import make_method
    from mjx_mips.search import iteration_key, make_search

    search = make_search(task, make_method(method, K, task.n_weights), physics=physics)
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


def bench_seeds(task, K: int, n_seeds: int, repeats: int, method: str, physics: str = "jax") -> dict:
    """A program of S = n_seeds seeds at K (`n_seeds=S`: one simulation of S * K worlds and the S
    means, the updates vmapped), iterated as the runner iterates it (train.steps, each phase
    waited for). -> compile_s (the first iteration's extra time), iteration_ms (the median of
    `repeats` iterations after it), seed_iterations_per_s = S / iteration time."""
    from mjx_mips.experiment.train import steps
    from mjx_mips.methods import make_method
    from mjx_mips.search import make_search, seed_keys

    search = make_search(task, make_method(method, K, task.n_weights), n_seeds=n_seeds, physics=physics)
    keys = seed_keys(list(range(n_seeds)))
    state, times = search.init(), []
    for step in steps(search, state, keys, 0, repeats + 1):
        times.append(step.rollout_s + step.update_s)
    t = statistics.median(times[1:])
    return {"compile_s": times[0] - t, "iteration_ms": 1e3 * t, "n_seeds": n_seeds, "seed_iterations_per_s": n_seeds / t}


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


def _rollouts(recs: list[dict]) -> list[dict]:
    """The batched-rollout records (either physics), by task, physics and K."""
    return sorted((r for r in recs if r["impl"] in ROLLOUT_IMPL.values()),
                  key=lambda r: (r["device"], r["date"][:10], r["task"], physics_of(r), r.get("substeps", 0), r["K"]))


def _where(r: dict) -> str:
    """A record's card and day, and the environment it was measured in where the record names one
    (XLA_FLAGS, JAX's memory fraction): the first cell of every table row, so records of several
    machines, dates and settings read apart."""
    return f"{r['device']}, {r['date'][:10]}" + (f", {r['env']}" if r.get("env") else "")


def rollout_table(recs: list[dict]) -> str:
    lines = [
        "| card, date | task | physics | K | T x substeps | steps/s | compile s | rollout ms | mujoco.rollout steps/s (host threads, K) | ratio | peak GiB |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    cpu = {(r["device"], r["task"]): r for r in recs if r["impl"].startswith("mujoco.rollout")}
    for r in _rollouts(recs):
        c = cpu.get((r["device"], r["task"]))
        cpu_cell = f"{_g(c['steps_per_s'])} ({c['impl'].split('(')[1].rstrip(')')}, K={c['K']})" if c else "-"
        peak = r.get("peak_bytes")
        lines.append(
            f"| {_where(r)} | {r['task']} | {physics_of(r)} | {r['K']} | {r['T'] - 1} x {r.get('substeps', '?')} | {_g(r['steps_per_s'])} | "
            f"{_g(r['compile_s'], '.1f')} | {_g(r.get('rollout_ms'), '.1f')} | {cpu_cell} | {_g(r['ratio'], '.1f')} | "
            f"{_g(peak / 2**30 if peak else None, '.2f')} |"
        )
    return "\n".join(lines) + "\n"


def iteration_table(recs: list[dict]) -> str:
    lines = ["| card, date | task | physics | K | substeps | method | iteration ms (as the runner runs it) | rollout phase ms (K + 1 rows) | "
             "update phase ms | compile s | one fused program: ms | its compile s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in recs:
        if r["impl"].startswith("iteration"):
            p = r.get("phases_ms", {})
            lines.append(
                f"| {_where(r)} | {r['task']} | {physics_of(r)} | {r['K']} | {r.get('substeps', '-')} | {r['impl'][11:-1]} | "
                f"{_g(r['iteration_ms'], '.2f')} | "
                f"{_g(p.get('rollout_ms'), '.2f')} | {_g(p.get('update_ms'), '.2f')} | {_g(r.get('compile_s'), '.1f')} | "
                f"{_g(r.get('fused_iteration_ms'), '.2f')} | {_g(r.get('fused_compile_s'), '.1f')} |"
            )
    return "\n".join(lines) + "\n"


def seeds_table(recs: list[dict]) -> str:
    lines = ["| card, date | task | physics | K | method | seeds | seed-iterations / s | ms / iteration (all seeds) | compile s |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in recs:
        if r["impl"].startswith("seeds"):
            lines.append(f"| {_where(r)} | {r['task']} | {physics_of(r)} | {r['K']} | {r['impl'][7:-1]} | {r['n_seeds']} | "
                         f"{_g(r['seed_iterations_per_s'], '.1f')} | {_g(r['iteration_ms'], '.1f')} | {_g(r.get('compile_s'), '.1f')} |")
    return "\n".join(lines) + "\n"


def faster_physics(recs: list[dict]) -> dict[str, dict]:
    """Per task measured with both physics: {task: {"faster": "jax" | "warp", "by": the ratio of
    the faster's to the slower's, "what": the measure}}. The measure is the iteration at K = 4096
    (what a run spends) where both have one, else the rollout's steps/s at the largest K both reached."""
    out = {}
    for task in sorted({r["task"] for r in recs}):
        its = {physics_of(r): r["iteration_ms"] for r in recs if r["task"] == task and r["impl"].startswith("iteration") and r["K"] == 4096}
        if len(its) == 2:
            fast = min(its, key=its.get)
            out[task] = {"faster": fast, "by": max(its.values()) / its[fast], "what": "iteration ms, K = 4096"}
            continue
        by_k = defaultdict(dict)
        for r in _rollouts(recs):
            if r["task"] == task:
                by_k[r["K"]][physics_of(r)] = r["steps_per_s"]
        both = [k for k, v in by_k.items() if "jax" in v and "warp" in v]
        if both:
            sps = {p: by_k[max(both)][p] for p in ("jax", "warp")}
            fast = max(sps, key=sps.get)
            out[task] = {"faster": fast, "by": sps[fast] / min(sps.values()), "what": f"steps/s, K = {max(both)}"}
    return out


def faster_table(recs: list[dict]) -> str:
    """`faster_physics` per card, then each K at which a card measured both physics' rollouts (what
    config.GPU_PHYSICS reads: the faster physics by the number of worlds simulated)."""
    lines = ["| card | task | faster physics | by | measured on |", "|---|---|---|---|---|"]
    devices = sorted({r["device"] for r in recs})
    for device in devices:
        for task, f in faster_physics([r for r in recs if r["device"] == device]).items():
            lines.append(f"| {device} | {task} | {f['faster']} | {f['by']:.2f}x | {f['what']} |")
    by_k = defaultdict(dict)
    for r in _rollouts(recs):
        by_k[(r["device"], r["task"], r.get("substeps"), r["K"])][physics_of(r)] = r
    rows = [(key, v) for key, v in sorted(by_k.items(), key=lambda kv: tuple(map(str, kv[0][:3])) + (kv[0][3],))
            if "jax" in v and "warp" in v]
    if rows:
        lines += ["", "| card, date | task | K | MJX (JAX) steps/s | MuJoCo Warp steps/s | faster |", "|---|---|---|---|---|---|"]
        for (device, task, _, K), v in rows:
            jax_sps, warp_sps = v["jax"]["steps_per_s"], v["warp"]["steps_per_s"]
            fast = f"warp {warp_sps / jax_sps:.2f}x" if warp_sps > jax_sps else f"jax {jax_sps / warp_sps:.2f}x"
            lines.append(f"| {_where(v['jax'])} | {task} | {K} | {_g(jax_sps)} | {_g(warp_sps)} | {fast} |")
    return "\n".join(lines) + "\n"


def em_table(recs: list[dict]) -> str:
    lines = ["| card, date | task | K | T | em_step ms (trajectory) | em_step ms (weighted) | NumPy float64 ms (printed eqs) | speed-up | rel. error of mu_w |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in recs:
        if r["impl"] == "em_step":
            lines.append(
                f"| {_where(r)} | {r['task']} | {r['K']} | {r['T']} | {_g(r['em_ms']['trajectory'], '.2f')} | {_g(r['em_ms']['weighted'], '.2f')} | "
                f"{_g(r['numpy_float64_ms'], '.1f')} | {_g(r['ratio'], '.3g')}x | {_g(r['mu_rel_err_vs_numpy'], '.1e')} |"
            )
    return "\n".join(lines) + "\n"


def default_run_table(recs: list[dict]) -> str:
    lines = ["| card, date | command | cache | wall s (start-up included) | compile s | iterations s | median ms / iteration |",
             "|---|---|---|---|---|---|---|"]
    for r in recs:
        if r["impl"].startswith("default run"):
            lines.append(f"| {_where(r)} | `{r['command']}` | {r['impl'].split(', ')[1]} | {_g(r['wall_s'], '.1f')} | {_g(r['compile_s'], '.1f')} | "
                         f"{_g(r['loop_s'], '.1f')} | {_g(r['median_iteration_ms'], '.1f')} |")
    return "\n".join(lines) + "\n"


def startup_table(recs: list[dict]) -> str:
    """Where the main job's wall time goes, per default-run record that says (bench_default_run's
    `parts`, `imports_s`, `tracing_s`, `xla_compile_s`; older records have none)."""
    lines = ["| card, date | command | cache | wall s | start | setup | compile (tracing, XLA) | loop | finish | exit | "
             "imports (in start and setup) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in recs:
        p = r.get("parts")
        if r["impl"].startswith("default run") and p:
            lines.append(f"| {_where(r)} | `{r['command']}` | {r['impl'].split(', ')[1]} | {_g(r['wall_s'], '.1f')} | "
                         f"{p['start']:.1f} | {p['setup']:.1f} | {p['compile']:.1f} ({_g(r.get('tracing_s'), '.1f')}, "
                         f"{_g(r.get('xla_compile_s'), '.1f')}) | {p['loop']:.1f} | {p['finish']:.1f} | {p['exit']:.1f} | "
                         f"{_g(r.get('imports_s'), '.1f')} |")
    return "\n".join(lines) + "\n"


def profile_table(recs: list[dict]) -> str:
    """Where one MJX physics step goes (bench.py --profile-K's records): the stages' shares, largest first."""
    lines = ["| card, date | task | K | substeps | us per world-step | stages (share of the step) |", "|---|---|---|---|---|---|"]
    for r in recs:
        if r["impl"] == "step profile":
            shares = ", ".join(f"{k} {100 * v:.0f} %" for k, v in r["shares"].items() if v >= 0.01)
            lines.append(f"| {_where(r)} | {r['task']} | {r['K']} | {r.get('substeps', '-')} | {r['us_per_world_step']:.3g} | {shares} |")
    return "\n".join(lines) + "\n"


# The performance targets (one H100): (what, task, how to read it off the records, target, unit).
# With both physics measured, each target reads the better of the two.
# The targets are a GPU's: read off the records of GPUs alone (a record's device is "<kind> (<platform>)").
def _gpu(recs):
    return [r for r in recs if r["device"].endswith("(gpu)")]


def _mjx(recs, task, K=65536):
    rows = [r for r in _gpu(recs) if r["impl"] in ROLLOUT_IMPL.values() and r["task"] == task and r["K"] == K]
    return max(rows, key=lambda r: r["steps_per_s"], default=None)


def _iteration(recs, task, K=4096):
    rows = [r for r in _gpu(recs) if r["impl"].startswith("iteration") and r["task"] == task and r["K"] == K]
    return min(rows, key=lambda r: r["iteration_ms"], default=None)


def _default(recs, which):
    rows = [r for r in _gpu(recs) if r["impl"] == f"default run, {which} cache"]
    return min(rows, key=lambda r: r["wall_s"], default=None)


TARGETS = (  # (what, the record it is read off, its field, goal, format); issue 38's for the iteration and the main job
    ("reach7 physics steps/s, K = 65536", lambda R: _mjx(R, "reach7"), "steps_per_s", ">= 2.5e8", ".3g"),
    ("reach7 vs mujoco.rollout on all host threads", lambda R: _mjx(R, "reach7"), "ratio", ">= 100x", ".1f"),
    ("planar 5-link (viapoint) physics steps/s, K = 65536", lambda R: _mjx(R, "viapoint"), "steps_per_s", ">= 4e8", ".3g"),
    ("hole vs mujoco.rollout on all host threads", lambda R: _mjx(R, "hole"), "ratio", ">= 10x", ".1f"),
    ("one iteration, reach7, K = 4096 (ms)", lambda R: _iteration(R, "reach7"), "iteration_ms", "<= 15", ".1f"),
    ("one iteration, viapoint, K = 4096 (ms)", lambda R: _iteration(R, "viapoint"), "iteration_ms", "<= 15", ".1f"),
    ("default run, cold cache, start to exit (s)", lambda R: _default(R, "cold"), "wall_s", "<= 15", ".1f"),
    ("default run, warm cache, start to exit (s)", lambda R: _default(R, "warm"), "wall_s", "<= 8", ".1f"),
)


def targets_table(recs: list[dict]) -> str:
    lines = ["| target | goal | measured |", "|---|---|---|"]
    for what, pick, field, goal, fmt in TARGETS:
        r = pick(recs) or {}
        v = r.get(field)
        by = f" ({'MuJoCo Warp, ' if physics_of(r) == 'warp' else ''}{_where(r)})" if v is not None else ""
        lines.append(f"| {what} | {goal} | {'not measured' if v is None else format(v, fmt) + by} |")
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
    by_task, colors = defaultdict(list), {}
    for r in _rollouts(recs):
        by_task[(r["task"], physics_of(r))].append((r["K"], r["steps_per_s"]))
    for (task, physics), pts in sorted(by_task.items()):  # MJX's JAX implementation solid, MuJoCo Warp dashed
        pts.sort()
        color = colors.setdefault(task, f"C{len(colors)}")
        style, name = {"jax": ("o-", "MJX (JAX)"), "warp": ("s--", "MuJoCo Warp"), "mjx-warp": ("^:", "MJX impl=warp")}[physics]
        ax.loglog(*zip(*pts), style, color=color, label=f"{task} {name}")
        if physics != "jax" and (task, "jax") in by_task:
            continue  # the task's mujoco.rollout line is drawn once
        cpu = [r for r in recs if r["task"] == task and r["impl"].startswith("mujoco.rollout")]
        if cpu:
            ax.axhline(cpu[0]["steps_per_s"], color=color, ls=":", lw=1, label=f"{task} {cpu[0]['impl']}")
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
    stacks = sorted({", ".join(f"{k} {v}" for k, v in r["versions"].items() if k in ("jax", "jaxlib", "mujoco", "mujoco_mjx", "warp_lang", "mujoco_warp") and v)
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
        + "\n## Batched rollouts (MJX's JAX implementation, MuJoCo Warp) against mujoco.rollout\n\n![steps/s](benchmarks.png)\n\n"
        + rollout_table(recs)
        + _section("One policy-search iteration, by phase", iteration_table(recs))
        + _section("A program of several seeds (`n_seeds`)", seeds_table(recs))
        + _section("Where one MJX physics step goes (`--profile-K`)", profile_table(recs))
        + _section("The faster physics per task", faster_table(recs))
        + _section("EM update against the printed equations in float64 NumPy", em_table(recs))
        + _section("The main job, start to exit (`sweeps/bench_default_run.py`)", default_run_table(recs))
        + _section("Where the main job's time goes (s)", startup_table(recs))
        + extra
    )
