"""The main job's wall time, start-up included: `python sweeps/run.py task=viapoint batch=4096
iterations=100` from a cold compilation cache (an empty folder), then again warm.

    python sweeps/bench_default_run.py --out results          # appends to results/benchmarks.json

Each run is a fresh process, timed from its start to its exit, so interpreter and JAX start-up,
tracing, compilation (or cache reads), the 100 iterations and the file writes all count. Where
the compile time goes: each run logs JAX's compilations (JAX_LOG_COMPILES=1), and its record
keeps the seconds of tracing and of XLA's compilation per program (`compile_by_program`: the
jitted function's name, e.g. `<lambda>` the physics, `update_one` the update phase, `sample`
the method's ask; a warm run's cache reads are not compilations). A cold run also starts with an
empty Warp kernel cache ($WARP_CACHE_PATH), which only physics=warp reads.

benchmarks.json is renamed into place whole (a kill leaves the old list or the new one). Exit
status: 0 done, a failed run's own status with its line (2 a bad --run override, 3 a run that
failed, ...), 2 bad input (a benchmarks.json that is not a JSON list of records), 6 --out
cannot be written (a file, not a folder; read-only), 130 interrupted (Ctrl-C or SIGTERM, at any
instant: one line; the run in progress is stopped, as a SIGTERM stops sweeps/run.py, and waited
for, and the temporary folders removed).
"""
from __future__ import annotations

import collections
import importlib.util
import json
import os
import pathlib
import re
import statistics
import subprocess
import sys
import tempfile
import time

import yaml

from mjx_mips.commands.common import Parser, Refused, cannot_write, check_folder_out, fail, one_line_refusals, out_path
from mjx_mips.experiment import interrupts

# sweeps/run.py as installed (mjx_mips.sweeps: the repository's sweeps/ in an editable install)
RUN_SCRIPT = importlib.util.find_spec("mjx_mips.sweeps.run").origin
STOP_WAIT_S = 60  # how long a run SIGTERM stopped may take to leave before it is killed


def run_child(cmd: list[str], env: dict) -> subprocess.CompletedProcess:
    """subprocess.run(cmd, capture_output=True, text=True, env=env), the child in a process group
    of its own (a Ctrl-C at the terminal reaches this process alone) and stopped with this one:
    an interrupt here (Ctrl-C, SIGTERM) is passed on to it as SIGTERM, which sweeps/run.py handles
    as Ctrl-C, and it is waited for (killed if it takes over STOP_WAIT_S) before the interrupt
    goes on, so that nothing writes into the folders the caller then removes."""
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, process_group=0)
    try:
        out, err = proc.communicate()
    except BaseException:
        stop(proc)
        raise
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err)


def stop(proc: subprocess.Popen) -> None:
    """SIGTERM to a child, then wait for it (SIGKILL after STOP_WAIT_S, or at a second interrupt)."""
    try:
        if proc.poll() is None:
            proc.terminate()
            proc.wait(timeout=STOP_WAIT_S)
    except BaseException:  # it did not leave in time, or a second Ctrl-C: no more waiting
        proc.kill()
        proc.wait()
        if not isinstance(sys.exc_info()[1], subprocess.TimeoutExpired):
            raise
    finally:
        for stream in (proc.stdout, proc.stderr):
            stream.close()


_LOGGED = re.compile(r"Finished (tracing|XLA compilation of) (?:jit\()?(.+?)\)?(?: for jit)? in ([0-9.eE+-]+) sec")


def compile_by_program(log: str) -> dict:
    """{program: {"trace_s", "compile_s"}} summed over JAX's compile log (JAX_LOG_COMPILES=1) in
    a process's stderr, the programs that took longest first (those over 0.05 s)."""
    seconds = collections.defaultdict(lambda: {"trace_s": 0.0, "compile_s": 0.0})
    for what, name, s in _LOGGED.findall(log):
        seconds[name]["trace_s" if what == "tracing" else "compile_s"] += float(s)
    ranked = sorted(seconds.items(), key=lambda kv: -(kv[1]["trace_s"] + kv[1]["compile_s"]))
    return {k: {x: round(y, 3) for x, y in v.items()} for k, v in ranked if v["trace_s"] + v["compile_s"] > 0.05}


def timed_run(args: list[str], cache: str, out: str) -> dict:
    """`python sweeps/run.py <args>` into out with the compilation cache at cache (and Warp's
    kernel cache beside it): its task (from its config.yaml), wall, compile and loop seconds,
    median iteration, where the compile time went, and versions. Raises Refused with run.py's own
    status and last line if it fails."""
    env = dict(os.environ, MJX_MIPS_CACHE=cache, WARP_CACHE_PATH=cache + "-warp", PYTHONUNBUFFERED="1",
               JAX_LOG_COMPILES="1")
    cmd = [sys.executable, RUN_SCRIPT, *args, f"out={out}", "progress=false"]
    t0 = time.perf_counter()
    r = run_child(cmd, env)
    wall = time.perf_counter() - t0
    if r.returncode != 0:  # run.py's status and its one line are the answer (2: a bad override, ...)
        last = (r.stderr.strip().splitlines() or ["(no message)"])[-1].removeprefix("error: ")
        raise Refused(f"python sweeps/run.py {' '.join(args)} exited with {r.returncode}: {last}",
                      r.returncode if 0 < r.returncode < 128 else 1)
    folder = next(pathlib.Path(out).glob("*/*/seed*/summary.json")).parent  # the run, not its seed<k>.lock beside it
    summary = json.loads((folder / "summary.json").read_text())
    rows = [json.loads(line) for line in (folder / "metrics.jsonl").read_text().splitlines()]
    task = yaml.safe_load((folder / "config.yaml").read_text())["task"]
    return {"task": task, "wall_s": wall, "compile_s": summary["compile_s"], "loop_s": summary["wall_s_this_session"],
            "median_iteration_ms": statistics.median(r["t_iter_ms"] for r in rows), "versions": summary["versions"],
            "compile_by_program": compile_by_program(r.stderr)}


@one_line_refusals
def main(argv=None) -> int:
    from mjx_mips.commands.bench_report import add_records, read_records

    interrupts.check()  # a signal recorded during this import: stop before any work
    p = Parser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=out_path, default="results", help="folder of benchmarks.json")
    p.add_argument("--run", nargs="*", default=["task=viapoint", "batch=4096", "iterations=100"], help="the run.py overrides")
    a = p.parse_args(argv)
    args = a.run
    out = pathlib.Path(a.out)
    read_records(out / "benchmarks.json")  # one that is not a list of records: said before the runs
    interrupts.check()  # a signal recorded during a lazy import: stop before starting or writing anything
    check_folder_out(out)  # before the work: a bad --out is said at once
    records = []
    with tempfile.TemporaryDirectory() as tmp:
        cache = os.path.join(tmp, "cache")
        for which in ("cold", "warm"):
            r = timed_run(args, cache, os.path.join(tmp, which))
            records.append({"task": r["task"], "impl": f"default run, {which} cache", "K": None, "T": None,
                            "device": r["versions"]["device"], "date": time.strftime("%Y-%m-%d %H:%M"),
                            "command": f"python sweeps/run.py {' '.join(args)}", **r})
            top = ", ".join(f"{k} {v['trace_s']:.1f} + {v['compile_s']:.1f}" for k, v in list(r["compile_by_program"].items())[:5])
            print(f"{which} cache: {r['wall_s']:.1f} s wall (compile {r['compile_s']:.1f} s, iterations "
                  f"{r['loop_s']:.1f} s, median {r['median_iteration_ms']:.1f} ms/iteration); "
                  f"tracing + compiling, s: {top}")
    interrupts.check()
    try:
        add_records(out / "benchmarks.json", records)
    except OSError as e:
        return fail(cannot_write(out, e, folder=True))
    return 0

