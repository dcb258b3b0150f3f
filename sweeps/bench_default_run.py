"""The main job's wall time, start-up included: `python sweeps/run.py task=viapoint batch=4096
iterations=100` from a cold compilation cache (an empty folder), then again warm.

    python sweeps/bench_default_run.py --out results          # appends to results/benchmarks.json

Each run is a fresh process, timed from its start to its exit, so interpreter and JAX start-up,
tracing, compilation (or cache reads), the 100 iterations and the file writes all count.
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent


def timed_run(args: list[str], cache: str, out: str) -> dict:
    env = dict(os.environ, MJX_MIPS_CACHE=cache, PYTHONUNBUFFERED="1")
    cmd = [sys.executable, str(ROOT / "sweeps" / "run.py"), *args, f"out={out}", "progress=false"]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"error: {' '.join(cmd)} exited with {r.returncode}: {r.stderr.strip().splitlines()[-1:]}")
    folder = next(pathlib.Path(out).glob("*/*/seed*"))
    summary = json.loads((folder / "summary.json").read_text())
    rows = [json.loads(line) for line in (folder / "metrics.jsonl").read_text().splitlines()]
    return {"wall_s": wall, "compile_s": summary["compile_s"], "loop_s": summary["wall_s_this_session"],
            "median_iteration_ms": statistics.median(r["t_iter_ms"] for r in rows), "versions": summary["versions"]}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="results", help="folder of benchmarks.json")
    p.add_argument("--run", nargs="*", default=["task=viapoint", "batch=4096", "iterations=100"], help="the run.py overrides")
    a = p.parse_args(argv)
    args = a.run
    records = []
    with tempfile.TemporaryDirectory() as tmp:
        cache = os.path.join(tmp, "cache")
        for which in ("cold", "warm"):
            r = timed_run(args, cache, os.path.join(tmp, which))
            records.append({"task": "viapoint", "impl": f"default run, {which} cache", "K": None, "T": None,
                            "device": r["versions"]["device"], "date": time.strftime("%Y-%m-%d %H:%M"),
                            "command": f"python sweeps/run.py {' '.join(args)}", **r})
            print(f"{which} cache: {r['wall_s']:.1f} s wall (compile {r['compile_s']:.1f} s, iterations "
                  f"{r['loop_s']:.1f} s, median {r['median_iteration_ms']:.1f} ms/iteration)")
    out = pathlib.Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "benchmarks.json"
    old = json.loads(path.read_text()) if path.exists() else []
    tmp_path = path.with_suffix(".json.tmp")
    tmp_path.write_text(json.dumps(old + records, indent=1) + "\n")
    os.replace(tmp_path, path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
