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

from mjx_mips.experiment import interrupts  # the standard library only


import argparse
import pathlib
import sys
import time

INTERRUPTED = "interrupted; rerun the same command to resume"  # as sweeps/run.py says it: the runs resume

# (label, the method's overrides)
CONFIGS = {
    "main": [
        ("mi_em_cond", ["method=mi_em_cond"]),
        ("mi_em_mix", ["method=mi_em_mix"]),
        ("mi_em_mix-max", ["method=mi_em_mix", "method.per_weight=max"]),
        ("reward_em", ["method=reward_em"]),
        ("pi2", ["method=pi2"]),
        ("mi_em_blend", ["method=mi_em_blend"]),
    ],
    "controls": [(f"reward_em-min_std{v}", ["method=reward_em", f"method.min_std={v}"]) for v in (0.03, 0.1, 0.3)]
    + [(f"mi_em_mix-const{v}", ["method=mi_em_mix", "method.relevance=constant", f"method.e_const={v}"]) for v in (0.25, 0.5, 0.75)],
    # the threshold chosen after the study (results/mi_weighting.md, "The confirmation"): run on
    # fresh seeds (--first-seed 100) before it counts
    "confirm": [("mi_em_cond-threshold0.25", ["method=mi_em_cond", "method.threshold=0.25"])],
}
# (task, iterations, seeds) per part
PARTS = {
    "switch_late": [("viapoint_switch100", 200, 10), ("viapoint_switch200", 300, 10)],
    "switch_early": [("viapoint_switch", 60, 10), ("viapoint_switch50", 80, 10)],
    "fixed": [("viapoint", 40, 5), ("reach7", 40, 5), ("multi_viapoint", 40, 5), ("hole_insert", 40, 5)],
}


def command_lines(part: str, out: str, batch: int, configs: list[str], only: list[str] | None = None,
                  iterations: int | None = None, seeds: int | None = None, task: str | None = None,
                  apart: bool = False, first_seed: int = 0) -> list[list[str]]:
    """The sweeps/run.py argument lists of one part (iterations, seeds: instead of the part's, for a
    quick try; task: that one of the part's tasks alone; apart: each seed a program of its own,
    seed=0,...,S-1 n_seeds=1, instead of the S seeds as one program; first_seed: seeds
    first_seed .. first_seed + S - 1 instead of 0 .. S - 1, fresh ones for a confirmation)."""
    lines = []
    for tasks, its, n in PARTS[part]:
        if task is not None and task != tasks:
            continue
        iterations_, seeds_ = iterations or its, seeds or n
        for group in configs:
            for label, overrides in CONFIGS[group]:
                if only and label not in only:
                    continue
                switch = part.startswith("switch")
                seeds_here = range(first_seed, first_seed + seeds_)
                seeding = ([f"seed={','.join(map(str, seeds_here))}", "n_seeds=1"] if apart
                           else [f"seed={first_seed}", f"n_seeds={seeds_}"])
                line = ["-m", f"task={tasks}", *overrides, f"label={label}", *seeding, f"batch={batch}",
                        f"iterations={iterations_}", f"out={out}", "progress=false"]
                lines.append(line + (["keep_checkpoints=true"] if switch else []))
    return lines


def prune_kept_checkpoints(out: pathlib.Path) -> int:
    """Delete the kept checkpoints of finished switch runs but the one at the switch. -> files deleted."""
    from mjx_mips.experiment.store import KEPT_CHECKPOINTS, kept_checkpoint_name
    from mjx_mips.tasks import get_task

    n = 0
    for kept in out.glob(f"*/*/seed*/{KEPT_CHECKPOINTS}"):
        run = kept.parent
        S = getattr(get_task(run.parent.parent.name), "switch_iteration", None)
        if S is None or not (run / "summary.json").exists():
            continue
        for f in kept.iterdir():
            if f.name != kept_checkpoint_name(S):
                f.unlink()
                n += 1
    return n


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--part", choices=sorted(PARTS), required=True)
    p.add_argument("--out", required=True, help="the runs' out= root")
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--configs", default="main,controls", help="groups of CONFIGS, comma-separated")
    p.add_argument("--only", default="", help="these labels alone, comma-separated (default: all)")
    p.add_argument("--task", help="one of the part's tasks alone (e.g. viapoint_switch100)")
    p.add_argument("--iterations", type=int, help="instead of the part's (a quick try, not the study)")
    p.add_argument("--seeds", type=int, help="instead of the part's (a quick try, not the study)")
    p.add_argument("--seeds-apart", action="store_true", help="each seed a program of its own (n_seeds=1): on jaxlib "
                   "0.10's CPU, mi_em_cond's vmapped update deadlocked (docs/method.md)")
    p.add_argument("--first-seed", type=int, default=0, help="seeds from this one on (fresh seeds for a confirmation)")
    p.add_argument("--dry-run", action="store_true", help="print the command lines, run nothing")
    a = p.parse_args(argv)
    groups = [g for g in a.configs.split(",") if g]
    bad = [g for g in groups if g not in CONFIGS]
    if bad:
        print(f"error: --configs={a.configs!r}: choose among {', '.join(CONFIGS)}", file=sys.stderr)
        return 2
    if a.first_seed < 0:
        print(f"error: --first-seed={a.first_seed}: need a seed >= 0", file=sys.stderr)
        return 2
    if a.task is not None and a.task not in [t for t, _, _ in PARTS[a.part]]:
        print(f"error: --task={a.task!r}: the part {a.part} has {', '.join(t for t, _, _ in PARTS[a.part])}", file=sys.stderr)
        return 2
    lines = command_lines(a.part, a.out, a.batch, groups, [o for o in a.only.split(",") if o], a.iterations, a.seeds, a.task, a.seeds_apart,
                          a.first_seed)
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

