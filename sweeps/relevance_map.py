"""The remembered relevance e_t(t) of an MI method over the iterations, as a heat map.

    python sweeps/relevance_map.py --task viapoint --iterations 40 --out results/relevance-viapoint.png
    python sweeps/relevance_map.py --task viapoint_switch100 --iterations 130 --out results/relevance-viapoint_switch100.png
    python sweeps/relevance_map.py --run <run folder> --out map.png     # a run made with keep_checkpoints=true

Without --run it makes the run (python sweeps/run.py task=<task> method=<method> seed=<seed>
iterations=<n> checkpoint_every=1 keep_checkpoints=true, in --runs, default a temporary folder)
and draws the checkpoint after every iteration.
"""
from __future__ import annotations

import argparse
import pathlib
import shutil
import sys
import tempfile


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--run", help="an existing run folder (its kept checkpoints)")
    p.add_argument("--task", default="viapoint")
    p.add_argument("--method", default="mi_em_cond")
    p.add_argument("--iterations", type=int, default=40)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--runs", help="where to make the run (default: a temporary folder, removed)")
    p.add_argument("--out", required=True, help="the PNG to write")
    a = p.parse_args(argv)
    from mjx_mips.analysis.relevance_map import heat_map, relevance_history
    from mjx_mips.experiment.results import load_run

    made = None
    if a.run is None:
        from mjx_mips import backend
        from mjx_mips.experiment import cli

        root = pathlib.Path(a.runs) if a.runs else pathlib.Path(made := tempfile.mkdtemp(prefix="relevance_map-"))
        backend.enable_compilation_cache()
        line = [f"task={a.task}", f"method={a.method}", f"seed={a.seed}", f"batch={a.batch}", f"iterations={a.iterations}",
                "checkpoint_every=1", "keep_checkpoints=true", "progress=false", f"out={root}"]
        status = cli.main(line)
        if status:
            return status
        run = root / a.task / a.method / f"seed{a.seed}"
    else:
        run = pathlib.Path(a.run)
    try:
        info = load_run(run)
        its, e = relevance_history(run)
    except ValueError as err:
        print(f"error: {str(err).splitlines()[0]}", file=sys.stderr)
        return 2
    task = info.task
    switch = getattr(task, "switch_iteration", None)
    after = task.at_iteration(switch) if switch is not None else task
    threshold = getattr(info.experiment.params, "threshold", None)
    title = (f"{info.experiment.run.task}, {info.experiment.method}, seed {info.experiment.run.seed}, K = {info.experiment.run.batch}: "
             "e_t after each update\n" + (f"the goal counts from iteration {switch} (dashed); " if switch is not None else "")
             + (f"white: e_t = {threshold} (the relevant timesteps' edge)" if threshold is not None else ""))
    heat_map(its, e, a.out, title, switch, getattr(after, "target_indices", ()), threshold)
    print(f"wrote {a.out} ({len(its)} iterations of {run})")
    if made:
        shutil.rmtree(made, ignore_errors=True)
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        sys.exit(130)
