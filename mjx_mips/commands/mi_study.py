"""Does MI weighting pay? The runs of the study (results/mi_weighting.md), as command lines of
sweeps/run.py, run in this one process (the compiled programs are shared between them).

    python sweeps/mi_study.py --part switch_late  --out results/mi_switch_runs      # S = 100, 200
    python sweeps/mi_study.py --part switch_early --out results/mi_switch_runs      # S = 20, 50
    python sweeps/mi_study.py --part fixed        --out results/mi_fixed_runs
    python sweeps/mi_study.py --part switch_late --batch 4096 --configs main --out ...   # the GPU rows
    python sweeps/mi_study.py --part fixed --dry-run                                 # print, run nothing

Every part runs every configuration (CONFIGS: the methods, then the two controls' grids) with
K = --batch (256), the seeds as one program (10 on the switch tasks, 5 on the fixed ones); the
switch runs keep their checkpoint at the switch (keep_checkpoints=true, the others deleted when
a run finishes: only it<S>.npz is read later). Rerunning resumes what is unfinished.
The command lines printed (and in the report's header) are the study; `python sweeps/run.py
<line>` runs any one of them alone.

Exit status: the largest of the runs' (sweeps/run.py's: 0 finished, 2 bad input, ...); 2 a bad
option of this script; 130 interrupted (Ctrl-C or SIGTERM, at any instant: one line, and the
run in progress stops as sweeps/run.py stops, resumable).
"""
from __future__ import annotations

import pathlib
import sys
import time

from mjx_mips.analysis.mi_study import CONFIGS, PARTS, command_lines, prune_kept_checkpoints
from mjx_mips.commands.common import Parser, Refused, one_line_refusals, out_path, positive, prng_seed
from mjx_mips.experiment import interrupts

INTERRUPTED = "interrupted; rerun the same command to resume"  # as sweeps/run.py says it: the runs resume


@one_line_refusals
def main(argv=None) -> int:
    p = Parser(description=__doc__.splitlines()[0])
    p.add_argument("--part", choices=sorted(PARTS), required=True)
    p.add_argument("--out", type=out_path, required=True, help="the runs' out= root")
    p.add_argument("--batch", type=positive, default=256)
    p.add_argument("--configs", default="main,controls", help="groups of CONFIGS, comma-separated")
    p.add_argument("--only", default="", help="these labels alone, comma-separated (default: all)")
    p.add_argument("--task", help="one of the part's tasks alone (e.g. viapoint_switch100)")
    p.add_argument("--iterations", type=positive, help="instead of the part's (a quick try, not the study)")
    p.add_argument("--seeds", type=positive, help="instead of the part's (a quick try, not the study)")
    p.add_argument("--seeds-apart", action="store_true", help="each seed a program of its own (n_seeds=1): on jaxlib "
                   "0.10's CPU, mi_em_cond's vmapped update deadlocked (docs/method.md)")
    p.add_argument("--first-seed", type=prng_seed, default=0, help="seeds from this one on (fresh seeds for a confirmation)")
    p.add_argument("--dry-run", action="store_true", help="print the command lines, run nothing")
    a = p.parse_args(argv)
    groups = [g for g in a.configs.split(",") if g]
    bad = [g for g in groups if g not in CONFIGS]
    if bad:
        print(f"error: --configs={a.configs!r}: choose among {', '.join(CONFIGS)}", file=sys.stderr)
        return 2
    only = [o for o in a.only.split(",") if o]
    labels = [label for g in groups for label, _ in CONFIGS[g]]
    if set(only) - set(labels):
        raise Refused(f"--only: {', '.join(sorted(set(only) - set(labels)))} is not a label of --configs={a.configs}; "
                      f"choose among {', '.join(labels)}")
    from mjx_mips.experiment.cli import check_out
    from mjx_mips.validation import ConfigError

    try:
        check_out(a.out)  # a run folder, or a file, said now: --dry-run's lines would be refused by every run
    except ConfigError as e:
        raise Refused("--" + str(e).splitlines()[0]) from None  # "--out='<path>': ... is a run's folder: ..."
    if a.task is not None and a.task not in [t for t, _, _ in PARTS[a.part]]:
        print(f"error: --task={a.task!r}: the part {a.part} has {', '.join(t for t, _, _ in PARTS[a.part])}", file=sys.stderr)
        return 2
    lines = command_lines(a.part, a.out, a.batch, groups, only, a.iterations, a.seeds, a.task, a.seeds_apart, a.first_seed)
    if a.dry_run:
        for line in lines:
            print("python sweeps/run.py " + " ".join(f"'{x}'" if "$" in x else x for x in line))
        return 0
    from mjx_mips import backend
    from mjx_mips.experiment import cli

    interrupts.check()  # a signal recorded during a lazy import: stop before any run starts
    backend.enable_compilation_cache()
    status = 0
    # The runs are cli.main calls in this process (Hydra's basic launcher: no child process), so
    # a Ctrl-C or SIGTERM stops the run in progress as it stops sweeps/run.py: cli.main prints
    # its one line and returns 130; one between two runs is run_main's (INTERRUPTED).
    for line in lines:
        t0 = time.time()
        print("== python sweeps/run.py " + " ".join(line), flush=True)
        status = max(status, cli.main(line))
        prune_kept_checkpoints(pathlib.Path(a.out))
        print(f"== {time.time() - t0:.1f} s, status {status}", flush=True)
        if status == 130:
            return status
    return status

