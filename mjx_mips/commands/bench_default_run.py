"""The main job's wall time, start-up included: `python sweeps/run.py task=viapoint batch=4096
iterations=100` from a cold compilation cache (an empty folder), then again warm.

    python sweeps/bench_default_run.py --out results          # appends to results/benchmarks.json

Each run is a fresh process, timed from its start to its exit, so interpreter and JAX start-up,
tracing, compilation (or cache reads), the 100 iterations and the file writes all count. Where
the time goes, in each record:
- `parts` (s), one after the other, adding up to the wall time: `start` (Python's start and the
  command's imports, to the command line's entry), `setup` (settings, Hydra, the model on the
  device, the initial state, with the imports made on the way), `compile` (the phases' first
  calls: tracing, XLA's compilations or the cache's reads, one batch run), `loop` (the
  iterations), `finish` (the final evaluation, the summaries), `exit` (Python's and JAX's
  shutdown); from the runner's marks (mjx_mips.experiment.timeline);
- `imports_s`: every import's seconds, wherever it happened (python -X importtime, its
  top-level imports' cumulative times: the imports are spread over start and setup);
- `compile_by_program`: the seconds of tracing (to a jaxpr and to MLIR) and of XLA's compilation
  per program, from JAX's log (JAX_LOG_COMPILES=1): the jitted function's name, e.g. `<lambda>`
  the physics, `update_one` the update phase, `sample` the method's ask; a warm run's cache reads
  are not compilations; `tracing_s` and `xla_compile_s` their sums over every program.
A cold run also starts with an empty Warp kernel cache ($WARP_CACHE_PATH), which only
physics=warp reads.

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
from mjx_mips.experiment import interrupts, timeline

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


_LOGGED = re.compile(r"Finished (tracing|jaxpr to MLIR module conversion|XLA compilation of) (?:jit\()?(.+?)\)?(?: for jit)? "
                     r"in ([0-9.eE+-]+) sec")
_IMPORTED = re.compile(r"^import time:\s+\d+ \|\s+(\d+) \| (\S)", re.M)  # a top-level import's cumulative microseconds


def compile_seconds(log: str) -> dict:
    """{program: {"trace_s", "compile_s"}} summed over JAX's compile log (JAX_LOG_COMPILES=1) in a
    process's stderr (trace_s: to a jaxpr and on to MLIR), the programs that took longest first."""
    seconds = collections.defaultdict(lambda: {"trace_s": 0.0, "compile_s": 0.0})
    for what, name, s in _LOGGED.findall(log):
        seconds[name]["compile_s" if what.startswith("XLA") else "trace_s"] += float(s)
    return dict(sorted(seconds.items(), key=lambda kv: -(kv[1]["trace_s"] + kv[1]["compile_s"])))


def compile_by_program(log: str) -> dict:
    """`compile_seconds` of the programs over 0.05 s, rounded to milliseconds."""
    return {k: {x: round(y, 3) for x, y in v.items()} for k, v in compile_seconds(log).items()
            if v["trace_s"] + v["compile_s"] > 0.05}


def imports_seconds(log: str) -> float:
    """Seconds of every import in a process's stderr under `python -X importtime`: the sum of its
    top-level imports' cumulative times (each import below them is inside one)."""
    return sum(int(us) for us, _ in _IMPORTED.findall(log)) / 1e6


def parts(t0: float, marks: list[tuple[str, float]], t_exit: float) -> dict | None:
    """The wall time of one run, t0 (its start) to t_exit, cut at the runner's first marks of each
    event (timeline.EVENTS) into start, setup, compile, loop, finish, exit (module docstring), in
    seconds; None if a mark is missing (a run that did not get that far)."""
    first = {}
    for event, t in marks:
        first.setdefault(event, t)
    if any(e not in first for e in timeline.EVENTS):
        return None
    edges = [t0] + [first[e] for e in timeline.EVENTS] + [t_exit]
    names = ("start", "setup", "compile", "loop", "finish", "exit")
    return {n: round(b - a, 3) for n, a, b in zip(names, edges, edges[1:])}


def timed_run(args: list[str], cache: str, out: str) -> dict:
    """`python sweeps/run.py <args>` into out with the compilation cache at cache (and Warp's
    kernel cache beside it): its task (from its config.yaml), wall, compile and loop seconds,
    median iteration, where the compile time went, and versions. Raises Refused with run.py's own
    status and last line if it fails."""
    marks = out + ".timeline"
    env = dict(os.environ, MJX_MIPS_CACHE=cache, WARP_CACHE_PATH=cache + "-warp", PYTHONUNBUFFERED="1",
               JAX_LOG_COMPILES="1", **{timeline.ENV: marks})
    cmd = [sys.executable, "-X", "importtime", RUN_SCRIPT, *args, f"out={out}", "progress=false"]
    t0 = timeline.now()
    r = run_child(cmd, env)
    t_exit = timeline.now()
    wall = t_exit - t0
    if r.returncode != 0:  # run.py's status and its one line are the answer (2: a bad override, ...)
        said = [line for line in r.stderr.strip().splitlines() if not line.startswith("import time:")]
        last = (said or ["(no message)"])[-1].removeprefix("error: ")
        raise Refused(f"python sweeps/run.py {' '.join(args)} exited with {r.returncode}: {last}",
                      r.returncode if 0 < r.returncode < 128 else 1)
    folder = next(pathlib.Path(out).glob("*/*/seed*/summary.json")).parent  # the run, not its seed<k>.lock beside it
    summary = json.loads((folder / "summary.json").read_text())
    rows = [json.loads(line) for line in (folder / "metrics.jsonl").read_text().splitlines()]
    task = yaml.safe_load((folder / "config.yaml").read_text())["task"]
    seconds = compile_seconds(r.stderr)
    return {"task": task, "wall_s": wall, "compile_s": summary["compile_s"], "loop_s": summary["wall_s_this_session"],
            "median_iteration_ms": statistics.median(r["t_iter_ms"] for r in rows), "versions": summary["versions"],
            "parts": parts(t0, timeline.read(marks), t_exit), "imports_s": round(imports_seconds(r.stderr), 3),
            "tracing_s": round(sum(v["trace_s"] for v in seconds.values()), 3),
            "xla_compile_s": round(sum(v["compile_s"] for v in seconds.values()), 3),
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
            cut = ", ".join(f"{k} {v:.1f}" for k, v in (r["parts"] or {}).items())
            print(f"{which} cache: {r['wall_s']:.1f} s wall (compile {r['compile_s']:.1f} s, iterations "
                  f"{r['loop_s']:.1f} s, median {r['median_iteration_ms']:.1f} ms/iteration); parts, s: {cut}; "
                  f"imports {r['imports_s']:.1f} s, tracing {r['tracing_s']:.1f} s, XLA {r['xla_compile_s']:.1f} s; "
                  f"tracing + compiling, s: {top}")
    interrupts.check()
    try:
        add_records(out / "benchmarks.json", records)
    except OSError as e:
        return fail(cannot_write(out, e, folder=True))
    return 0

