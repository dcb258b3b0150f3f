"""The remembered relevance e_t(t) of an MI method over the iterations, as a heat map.

    python sweeps/relevance_map.py --task viapoint --iterations 40 --out results/relevance-viapoint.png
    python sweeps/relevance_map.py --task viapoint_switch100 --iterations 130 --out results/relevance-viapoint_switch100.png
    python sweeps/relevance_map.py --task multi_viapoint --memory test --out map.png   # the relevance tested against the null
    python sweeps/relevance_map.py --run <run folder> --out map.png     # a run made with keep_checkpoints=true

Without --run it makes the run (python sweeps/run.py task=<task> method=<method>
method.memory=<memory> seed=<seed> iterations=<n> checkpoint_every=1 keep_checkpoints=true, label
<method> or <method>-<memory>, in --runs, default a temporary folder) and draws the checkpoint
after every iteration.

The PNG is renamed into place whole. Exit status: 0 written, 2 bad input (an option, a run
without kept checkpoints or remembered relevance), 6 --out cannot be written, 130 interrupted
(Ctrl-C or SIGTERM, at any instant: one line); making the run, sweeps/run.py's statuses.
"""
from __future__ import annotations

import pathlib
import shutil
import tempfile

from mjx_mips.commands.common import (Parser, Refused, batch_size, cannot_write, check_file_out, fail, in_path, one_line_refusals,
                                      open_run, out_path, positive, prng_seed)
from mjx_mips.experiment import interrupts


@one_line_refusals
def main(argv=None) -> int:
    p = Parser(description=__doc__.splitlines()[0])
    p.add_argument("--run", type=in_path, help="an existing run folder (its kept checkpoints)")
    p.add_argument("--task", default="viapoint")
    p.add_argument("--method", default="mi_em_cond")
    p.add_argument("--memory", choices=("max", "test", "none"), default="max",
                   help="the method's method.memory (test: the relevance tested against the MI's null)")
    p.add_argument("--iterations", type=positive, default=40)
    p.add_argument("--seed", type=prng_seed, default=0)
    p.add_argument("--batch", type=batch_size, default=256)
    p.add_argument("--runs", type=in_path, help="where to make the run (default: a temporary folder, removed)")
    p.add_argument("--out", type=out_path, required=True, help="the PNG to write")
    a = p.parse_args(argv)
    from mjx_mips.analysis.relevance_map import heat_map, relevance_history

    interrupts.check()  # a signal recorded during a lazy import: stop before making or writing anything
    check_file_out(a.out)  # said before the run is made, not after
    made = None
    try:
        if a.run is None:
            from mjx_mips import backend
            from mjx_mips.experiment import cli

            interrupts.check()  # recorded during these imports: run_main's line, not the run's
            root = pathlib.Path(a.runs) if a.runs else pathlib.Path(made := tempfile.mkdtemp(prefix="relevance_map-"))
            backend.enable_compilation_cache()
            label = a.method + ("" if a.memory == "max" else f"-{a.memory}")
            line = [f"task={a.task}", f"method={a.method}", f"method.memory={a.memory}", f"label={label}", f"seed={a.seed}",
                    f"batch={a.batch}", f"iterations={a.iterations}",
                    "checkpoint_every=1", "keep_checkpoints=true", "progress=false", f"out={root}"]
            status = cli.main(line)
            if status:
                return status
            run = root / a.task / label / f"seed{a.seed}"
        else:
            run = pathlib.Path(a.run)
        try:
            info = open_run(run)  # a folder that is not a run: one line, status 2 (damaged: 5)
            its, e = relevance_history(run)
        except ValueError as err:
            raise Refused(str(err).splitlines()[0]) from None
        task = info.task
        switch = getattr(task, "switch_iteration", None)
        after = task.at_iteration(switch) if switch is not None else task
        threshold = getattr(info.experiment.params, "threshold", None)
        memory = getattr(info.experiment.params, "memory", None)
        title = (f"{info.experiment.run.task}, {info.experiment.method}" + (f" (memory={memory})" if memory else "")
                 + f", seed {info.experiment.run.seed}, K = {info.experiment.run.batch}: "
                 "e_t after each update\n" + (f"the goal counts from iteration {switch} (dashed); " if switch is not None else "")
                 + (f"white: e_t = {threshold} (the relevant timesteps' edge)" if threshold is not None else ""))
        interrupts.check()
        try:
            heat_map(its, e, a.out, title, switch, getattr(after, "target_indices", ()), threshold)
        except OSError as err:
            return fail(cannot_write(a.out, err))
        print(f"wrote {a.out} ({len(its)} iterations of {run})")
        return 0
    finally:
        if made:  # the temporary run folder goes, whatever became of the command (an interrupt too)
            shutil.rmtree(made, ignore_errors=True)

