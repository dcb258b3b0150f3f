"""Benchmarks: batched MJX rollouts against mujoco.rollout, one policy-search iteration by phase,
and the EM update against the printed equations in float64 NumPy.

    python sweeps/bench.py                                   # viapoint, reach7, hole, hole_insert; K up to 65536
    python sweeps/bench.py --tasks viapoint --K 1024,4096 --cpu-K 1024 --out /tmp/bench
    python sweeps/bench.py --physics jax,warp --seeds 10     # both physics; and a program of 10 seeds at --iter-K
    python sweeps/bench.py --tasks viapoint --substeps 1     # another number of physics steps per control step
    python sweeps/bench.py --tasks viapoint --skip cpu,mjx,iteration,em --profile-K 256   # where one MJX step goes

--solver-iterations N sets the constraint solver's iterations likewise (recorded with the rollout rows).
--substeps N simulates every task with N physics steps per control step (timestep control_dt / N)
instead of its own: what the number costs, recorded with each row (a task's own number is part of
its definition: tasks/README.md). --profile-K K adds, per task, the share of each MJX stage
(kinematics, crb, the solver, ...) of one physics step at K worlds (`analysis.benchmarks.step_profile`).

--physics: the simulations measured, each a row of its own (jax: MJX's JAX implementation, the
default; warp: MuJoCo Warp, `pip install -e ".[warp]"`; mjx-warp: MJX's own route to MuJoCo Warp,
mujoco.mjx.put_model(m, impl="warp"), its rollouts alone, for comparison: no run uses it); the
rollouts, the iteration and the seed program are measured with each, mujoco.rollout and the EM
update once. With warp or mjx-warp, JAX leaves Warp room on the GPU (config.WARP_JAX_MEMORY_FRACTION,
unless XLA_PYTHON_CLIENT_MEM_FRACTION is set). --seeds S adds the
seed-iterations per second of one program of S seeds (`n_seeds=S`) at --iter-K.

The default tasks are the three arms and hole_insert, the redesigned slot task (the other planar
tasks simulate the same arm as viapoint). Appends one record per measurement to <out>/benchmarks.json (also, as it goes, to
benchmarks.json.partial, which survives a kill; at its end a run removes its own lines from it, never those a
killed run left) and prints a table; `python sweeps/bench_report.py`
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

import dataclasses
import json
import os
import pathlib
import sys
import time

from mjx_mips import backend
from mjx_mips.analysis.benchmarks import (DEFAULT_TASKS, ROLLOUT_IMPL, bench_cpu, bench_em, bench_iteration, bench_mjx,
                                          bench_mjx_warp_impl, bench_seeds, peak_memory_bytes, step_profile)
from mjx_mips.commands.bench_report import add_records, read_records
from mjx_mips.commands.common import (Parser, Refused, batch_size, batch_sizes, cannot_write, check_folder_out, non_negative,
                                      one_line_refusals, out_path, positive)
from mjx_mips.experiment import interrupts


def append_line(path: pathlib.Path, rec: dict) -> bytes:
    """One record as a JSON line at the end of the .partial log. A line a kill tore (no newline
    at the end of the file) is left as it is and this record starts a line of its own. -> the
    line written (without the newline)."""
    line = json.dumps(rec).encode()
    with open(path, "a+b") as f:
        torn = False
        if f.seek(0, os.SEEK_END) > 0:
            f.seek(-1, os.SEEK_END)
            torn = f.read(1) != b"\n"
        f.write((b"\n" if torn else b"") + line + b"\n")
    return line


def drop_lines(path: pathlib.Path, mine: list[bytes]) -> None:
    """The .partial log without this process's lines (mine, each once), removed if nothing else
    is left: the lines of an earlier bench that was killed (records that never reached
    benchmarks.json) are not this process's to delete. Raises OSError."""
    from mjx_mips.experiment.store import atomic_write

    if not path.exists():
        return
    rest, left = [], list(mine)
    for line in path.read_bytes().split(b"\n"):
        if line in left:
            left.remove(line)
        elif line:
            rest.append(line)
    if rest:
        atomic_write(path, b"".join(line + b"\n" for line in rest))
    else:
        path.unlink()


PARTS = ("mjx", "cpu", "iteration", "fused", "em")  # what --skip can leave out (mjx: the batched rollouts, either physics)


@one_line_refusals
def main(argv=None) -> int:
    from mjx_mips.tasks import get_task, task_names

    interrupts.check()  # a signal recorded during this import: stop before any work
    p = Parser(description=__doc__.splitlines()[0])
    physics = [n for n in task_names() if get_task(n).physics]
    p.add_argument("--tasks", default=",".join(DEFAULT_TASKS), help=f"physics tasks: {', '.join(physics)}")
    p.add_argument("--K", type=batch_sizes, default="1024,4096,16384,65536", help="batch sizes of the MJX rollout sweep")
    p.add_argument("--cpu-K", type=batch_size, default=4096, help="batch of the mujoco.rollout baseline")
    p.add_argument("--iter-K", type=batch_size, default=4096, help="batch of the iteration and EM benchmarks")
    p.add_argument("--repeats", type=positive, default=5)
    p.add_argument("--chunk", type=positive, default=None, help="rollout chunk size (bounds memory)")
    p.add_argument("--method", default="mi_em")
    p.add_argument("--physics", default="jax", help="comma-separated simulations to measure: jax, warp")
    p.add_argument("--seeds", type=non_negative, default=0, help="also time one program of this many seeds at --iter-K (0: none)")
    p.add_argument("--substeps", type=positive, default=None,
                   help="simulate every task with this many physics steps per control step (timestep control_dt / N) "
                        "instead of its own, to measure what they cost (default: each task's)")
    p.add_argument("--solver-iterations", type=positive, default=None,
                   help="the constraint solver's iterations per physics step instead of each task's (Task.solver_iterations)")
    p.add_argument("--profile-K", type=non_negative, default=0,
                   help="also profile one MJX physics step of each task at this K: each stage's share (0: none)")
    p.add_argument("--skip", default="", help=f"comma-separated parts to skip: {','.join(PARTS)}")
    p.add_argument("--out", type=out_path, default="results")
    a = p.parse_args(argv)
    names = [t for t in a.tasks.split(",") if t]
    if not names:
        raise Refused(f"--tasks={a.tasks!r}: name one or more physics tasks, comma-separated: {', '.join(physics)}")
    for n in names:
        if n not in physics:
            raise Refused(f"--tasks: {n!r} is not a physics task; choose from {', '.join(physics)}")
    skip = set(a.skip.split(",")) - {""}
    if skip - set(PARTS):
        raise Refused(f"--skip: {', '.join(sorted(skip - set(PARTS)))} is not a part; choose from {','.join(PARTS)}")
    from mjx_mips.methods import method_names

    if a.method not in method_names():
        raise Refused(f"--method={a.method!r}: choose from {', '.join(method_names())}")
    a.physics = [x for x in a.physics.split(",") if x]
    if not a.physics or set(a.physics) - set(ROLLOUT_IMPL):
        raise Refused(f"--physics={','.join(a.physics)!r}: name one or more of {', '.join(ROLLOUT_IMPL)}, comma-separated")
    if {"warp", "mjx-warp"} & set(a.physics):  # before the work: what MuJoCo Warp lacks here, or a graph mode it does not know
        from mjx_mips import warp_physics
        from mjx_mips.experiment.config import leave_room_for_warp
        from mjx_mips.validation import ConfigError

        leave_room_for_warp([{"physics": "warp"}])  # before Warp starts JAX: room on the GPU for Warp's buffers
        why = warp_physics.unavailable()  # Warp started, before anything imports mujoco.mjx (MJX's own route needs it)
        if why:
            raise Refused(f"--physics=warp: {why}")
        try:
            warp_physics.graph_mode()
        except ConfigError as e:
            raise Refused(str(e)) from None
    out = pathlib.Path(a.out)
    Ks = list(a.K)
    read_records(out / "benchmarks.json")  # one that is not a list of records: said before the work
    interrupts.check()  # a signal recorded during a lazy import: stop before writing anything
    check_folder_out(out)  # before the work: a bad --out is said at once
    return measure(a, argv, names, Ks, skip, out)  # a file that could not be written: Refused, one line


def measure(a, argv, names: list[str], Ks: list[int], skip: set[str], out: pathlib.Path) -> int:
    """The benchmarks main asked for, their records added to <out>/benchmarks.json, the table
    printed. Raises Refused (a file that cannot be written: status 6)."""
    from mjx_mips.tasks import get_task

    date = time.strftime("%Y-%m-%d %H:%M")
    versions = backend.versions()
    nthread = os.cpu_count() or 1
    command = ("python sweeps/bench.py " + " ".join(argv if argv is not None else sys.argv[1:])).strip()
    records, table, logged = [], [], []
    warp_graph = None
    if "warp" in a.physics:
        from mjx_mips import warp_physics

        warp_graph = warp_physics.graph_mode()  # how a GPU runs the episodes ($MJX_MIPS_WARP_GRAPH)

    def emit(rec: dict) -> None:
        rec = {"device": versions["device"], "date": date, "command": command, "versions": versions} | rec
        records.append(rec)
        interrupts.check()  # a signal recorded during a lazy import (mujoco's): stop before writing
        try:
            logged.append(append_line(out / "benchmarks.json.partial", rec))  # survives a kill mid-run
        except OSError as e:
            raise cannot_write(out, e, folder=True) from None

    for name in names:
        task = get_task(name)
        if a.substeps is not None:
            task = dataclasses.replace(task, substeps=a.substeps)  # the model's timestep follows (Task.timestep)
        if a.solver_iterations is not None:
            task = dataclasses.replace(task, solver_iterations=a.solver_iterations)
        T = task.horizon
        cpu = None
        if "cpu" not in skip:
            cpu = bench_cpu(task, a.cpu_K, nthread)
            emit({"task": name, "K": a.cpu_K, "T": T, "impl": f"mujoco.rollout ({nthread} threads)",
                  "steps_per_s": cpu["steps_per_s"], "substeps": task.substeps})
            table.append((name, a.cpu_K, "mujoco.rollout", cpu["steps_per_s"], None, None, None))
        for physics in a.physics:
            where = "" if physics == "jax" else f" ({physics})"
            graph = {"warp_graph": warp_graph} if physics == "warp" else {}
            if physics == "mjx-warp":  # MJX's own route, for comparison: its rollouts alone
                if "mjx" not in skip:
                    for K in Ks:
                        r = bench_mjx_warp_impl(task, K, a.repeats)
                        ratio = r["steps_per_s"] / cpu["steps_per_s"] if cpu else None
                        emit({"task": name, "K": K, "T": T, "impl": ROLLOUT_IMPL[physics], "physics": physics,
                              "steps_per_s": r["steps_per_s"], "cpu_rollout_steps_per_s": cpu["steps_per_s"] if cpu else None,
                              "ratio": ratio, "compile_s": r["compile_s"], "rollout_ms": 1e3 * r["seconds"], "ee_zero": r["ee_zero"],
                              "substeps": task.substeps, "peak_bytes": peak_memory_bytes()})
                        table.append((name, K, ROLLOUT_IMPL[physics], r["steps_per_s"], ratio, r["compile_s"], 1e3 * r["seconds"]))
                continue
            if "mjx" not in skip:
                for K in Ks:
                    r = bench_mjx(task, K, a.repeats, a.chunk, physics)
                    ratio = r["steps_per_s"] / cpu["steps_per_s"] if cpu else None
                    emit({"task": name, "K": K, "T": T, "impl": ROLLOUT_IMPL[physics], "physics": physics, **graph,
                          "steps_per_s": r["steps_per_s"], "cpu_rollout_steps_per_s": cpu["steps_per_s"] if cpu else None,
                          "ratio": ratio, "compile_s": r["compile_s"], "rollout_ms": 1e3 * r["seconds"],
                          "substeps": task.substeps, "solver_iterations": int(task.load_model().opt.iterations),
                          "peak_bytes": peak_memory_bytes()})
                    table.append((name, K, ROLLOUT_IMPL[physics], r["steps_per_s"], ratio, r["compile_s"], 1e3 * r["seconds"]))
            if "iteration" not in skip:
                r = bench_iteration(task, a.iter_K, a.repeats, a.method, fused="fused" not in skip, physics=physics)
                emit({"task": name, "K": a.iter_K, "T": T, "impl": f"iteration ({a.method})", "physics": physics, **graph, **r,
                      "substeps": task.substeps, "peak_bytes": peak_memory_bytes()})
                table.append((name, a.iter_K, f"iteration {a.method}{where}", None, None, r["compile_s"], r["iteration_ms"]))
                if "fused_iteration_ms" in r:
                    table.append((name, a.iter_K, "  fused, one program", None, None, r["fused_compile_s"], r["fused_iteration_ms"]))
            if a.seeds:
                r = bench_seeds(task, a.iter_K, a.seeds, a.repeats, a.method, physics)
                emit({"task": name, "K": a.iter_K, "T": T, "impl": f"seeds ({a.method})", "physics": physics, **graph, **r,
                      "substeps": task.substeps, "peak_bytes": peak_memory_bytes()})
                table.append((name, a.iter_K, f"{a.seeds} seeds{where}", r["seed_iterations_per_s"], None, r["compile_s"],
                              r["iteration_ms"]))
        if a.profile_K:
            r = step_profile(task, a.profile_K)
            emit({"task": name, "K": a.profile_K, "T": T, "impl": "step profile", "physics": "jax", "substeps": task.substeps, **r})
            top = ", ".join(f"{k} {100 * v:.0f} %" for k, v in list(r["shares"].items())[:3])
            table.append((name, a.profile_K, f"step: {top}", None, None, None, 1e-3 * r["us_per_world_step"] * a.profile_K))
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
        drop_lines(out / "benchmarks.json.partial", logged)  # its own records alone: they are in benchmarks.json now
    except OSError as e:
        raise cannot_write(out, e, folder=True) from None
    print(f"\n{versions['device']}, {date}, {nthread} host threads, jax {versions['jax']}, mujoco-mjx {versions['mujoco_mjx']}")
    print(f"{'task':16s} {'K':>6s} {'impl':24s} {'steps/s':>10s} {'ratio':>8s} {'compile s':>9s} {'ms':>9s}"
          "   (seeds: seed-iterations/s in the steps/s column)")
    for name, K, impl, sps, ratio, comp, ms in table:
        f = lambda x, fmt: format(x, fmt) if x is not None else "-"  # noqa: E731
        print(f"{name:16s} {K:6d} {impl:24s} {f(sps, '10.3g'):>10s} {f(ratio, '8.1f'):>8s} {f(comp, '9.1f'):>9s} {f(ms, '9.2f'):>9s}")
    return 0

