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
a run finishes: only it<S>.npz is read later; only the study's own run folders are pruned,
`mjx_mips.analysis.mi_study.prune_kept_checkpoints`). Rerunning resumes what is unfinished.
The command lines printed (and in the report's header) are the study; `python sweeps/run.py
<line>` runs any one of them alone. Every line is checked as sweeps/run.py checks it before any
of them runs (--dry-run too, which prints them shell-quoted).

Exit status: the largest of the runs' (sweeps/run.py's: 0 finished, 2 bad input, ...); 2 a bad
option of this script, an --out or a line sweeps/run.py would refuse, or a selection of no run
(nothing ran); a line's own status where sweeps/run.py would refuse it for its run folders (4
busy, 5 damaged: nothing ran); 5 a run folder the study would prune that it does not recognise
as its own (a symbolic link on its way from --out, a file in checkpoints/ that is no kept
checkpoint of the run): one line, nothing deleted; 130 interrupted (Ctrl-C or SIGTERM, at any
instant: one line, and the run in progress stops as sweeps/run.py stops, resumable).
"""
from __future__ import annotations

import shlex
import time

from mjx_mips.analysis.mi_study import CONFIGS, PARTS, command_lines, prune_kept_checkpoints
from mjx_mips.commands.common import DAMAGED, Parser, Refused, batch_size, one_line_refusals, out_path, positive, prng_seed
from mjx_mips.experiment import interrupts

INTERRUPTED = "interrupted; rerun the same command to resume"  # as sweeps/run.py says it: the runs resume


@one_line_refusals
def main(argv=None) -> int:
    p = Parser(description=__doc__.splitlines()[0])
    p.add_argument("--part", choices=sorted(PARTS), required=True)
    p.add_argument("--out", type=out_path, required=True, help="the runs' out= root")
    p.add_argument("--batch", type=batch_size, default=256)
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
    if bad or not groups:
        raise Refused(f"--configs={a.configs!r}: name one or more of {', '.join(CONFIGS)}, comma-separated")
    only = [o for o in a.only.split(",") if o]
    labels = [label for g in groups for label, _ in CONFIGS[g]]
    if set(only) - set(labels):
        raise Refused(f"--only: {', '.join(sorted(set(only) - set(labels)))} is not a label of --configs={a.configs}; "
                      f"choose among {', '.join(labels)}")
    if a.task is not None and a.task not in [t for t, _, _ in PARTS[a.part]]:
        raise Refused(f"--task={a.task!r}: the part {a.part} has {', '.join(t for t, _, _ in PARTS[a.part])}")
    lines = command_lines(a.part, a.out, a.batch, groups, only, a.iterations, a.seeds, a.task, a.seeds_apart, a.first_seed)
    if not lines:
        raise Refused(f"--part {a.part} with these options selects no run (--configs={a.configs}, --only={a.only!r})")
    from mjx_mips import backend

    interrupts.check()  # a signal recorded during a lazy import: stop before any check or run starts
    runs = checked_runs(a.out, lines)  # every line as sweeps/run.py checks it, before any runs (--dry-run's too)
    if a.dry_run:
        for line in lines:
            print(shown(line))
        return 0
    from mjx_mips.experiment import cli

    backend.enable_compilation_cache()
    status, start, compiled = 0, time.time(), 0.0
    # The runs are cli.main calls in this process (Hydra's basic launcher: no child process), so
    # a Ctrl-C or SIGTERM stops the run in progress as it stops sweeps/run.py: cli.main prints
    # its one line and returns 130; one between two runs is run_main's (INTERRUPTED). The lines
    # that share a task, K and seeds share their compiled programs (mjx_mips.search.shared).
    for line, seeds in zip(lines, runs):
        t0 = time.time()
        print("== " + shown(line), flush=True)
        todo = [one for one in seeds if not (one.folder / "summary.json").exists()]
        status = max(status, cli.main(line))
        if status == 130:
            return status
        prune(seeds)  # this line's runs alone: never a run the study did not make
        seconds = compile_seconds(todo)
        compiled += seconds
        print(f"== {time.time() - t0:.1f} s (compile {seconds:.1f} s), status {status}", flush=True)
    wall = time.time() - start
    print(f"== the study ({len(lines)} command lines): {wall:.1f} s, of which {compiled:.1f} s compiling "
          f"({100 * compiled / max(wall, 1e-9):.0f} %), status {status}", flush=True)
    return status


def compile_seconds(runs: list) -> float:
    """The seconds a line's runs spent in their first calls of the phases (compile_s of their
    summaries: tracing, compilation or the cache's reads, one batch), once per program of seeds
    (the S seeds of one share the figure: each counts 1/S of it); the runs that did not finish
    (failed, interrupted) count nothing."""
    import json

    from mjx_mips.experiment.store import read_regular

    total = 0.0
    for one in runs:
        try:
            summary = json.loads(read_regular(one.folder / "summary.json"))
            total += float(summary["compile_s"]) / int(summary.get("n_seeds_together", 1))
        except (OSError, ValueError, KeyError, TypeError):
            pass  # no summary, or not one this study reads
    return total


def shown(line: list[str]) -> str:
    """A command line as a shell reads it back (each word quoted where it needs to be)."""
    return "python sweeps/run.py " + " ".join(shlex.quote(x) for x in line)


def checked_runs(out: str, lines: list[list[str]]) -> list[list]:
    """Every line checked as sweeps/run.py checks its command line before it runs anything
    (`cli.validate_all`: settings, out=, run folders), its runs' folders under out= itself (Hydra
    reads an out= with spaces at its ends, commas or ${...} as another path, or several), and
    their kept checkpoints prunable (`study_checkpoints`: no link out of out=, nothing the study
    did not make). -> per line, its one-seed Experiments. Raises Refused: the line's status
    (2 bad input, 4 busy, 5 damaged, ...) and its one line."""
    from mjx_mips.experiment import cli
    from mjx_mips.experiment.config import RunSettings
    from mjx_mips.validation import ConfigError

    interrupts.check()  # a signal recorded during these imports (Hydra, JAX): stop before any check
    try:
        RunSettings(out=out)  # out='  /abs' and control characters, refused as sweeps/run.py refuses them
        cli.check_out(out)  # a run folder, or a file, said now: every run would be refused
    except ConfigError as e:
        raise Refused("--" + str(e).splitlines()[0]) from None  # "--out='<path>': ... is a run's folder: ..."
    runs = []
    for line in lines:
        try:
            seeds = [one for exp in cli.validate_all(line) for one in exp.seeds()]
        except Exception as e:  # noqa: BLE001 - what sweeps/run.py would refuse, as it says it
            status, message = cli.failure(e)
            raise Refused(f"{shown(line)} would be refused: {message}", status) from None
        if any(one.run.out != out for one in seeds):
            raise Refused(f"--out={out!r}: sweeps/run.py reads out={out} as {', '.join(sorted({o.run.out for o in seeds}))}: "
                          "choose an --out without Hydra's special characters (, $ { } [ ] ' \" = and spaces at its ends)")
        prune(seeds, dry=True)
        runs.append(seeds)
    return runs


def prune(seeds: list, dry: bool = False) -> None:
    """The kept checkpoints of these runs pruned (`prune_kept_checkpoints`), or (dry) only
    checked to be prunable. Raises Refused (status 5) at a folder the study did not make."""
    from mjx_mips.analysis.mi_study import study_checkpoints
    from mjx_mips.experiment.store import Damaged

    try:
        if dry:
            for one in seeds:
                study_checkpoints(one)
        else:
            prune_kept_checkpoints(seeds)
    except Damaged as e:
        raise Refused(str(e).splitlines()[0], DAMAGED) from None
