"""The runs of the MI-weighting study (results/mi_weighting.md) as command lines of
`python sweeps/run.py` (`python sweeps/mi_study.py` runs them): its configurations (CONFIGS), its
parts (PARTS: the late and early switches, the fixed tasks) and `command_lines` of a part.
mjx_mips.analysis.mi_weighting reads the runs they make.
"""
from __future__ import annotations

import pathlib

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
    # the relevance tested against the MI's null with a forgetting memory (results/mi_weighting_k.md,
    # issue 37): alpha = 0.05, half_life = 10, the defaults of memory=test
    "tested": [("mi_em_cond-test", ["method=mi_em_cond", "method.memory=test"]),
               ("mi_em_mix-max-test", ["method=mi_em_mix", "method.per_weight=max", "method.memory=test"])],
    # the reference and the two controls the earlier study compared (one value each)
    "compared": [("reward_em", ["method=reward_em"]),
                 ("reward_em-min_std0.03", ["method=reward_em", "method.min_std=0.03"]),
                 ("mi_em_mix-const0.25", ["method=mi_em_mix", "method.relevance=constant", "method.e_const=0.25"]),
                 ("pi2", ["method=pi2"])],
}


# (task, iterations, seeds) per part
PARTS = {
    "switch_late": [("viapoint_switch100", 200, 10), ("viapoint_switch200", 300, 10)],
    "switch_early": [("viapoint_switch", 60, 10), ("viapoint_switch50", 80, 10)],
    "fixed": [("viapoint", 40, 5), ("reach7", 40, 5), ("multi_viapoint", 40, 5), ("hole_insert", 40, 5)],
    # the study at both K (results/mi_weighting_k.md): 10 seeds, hole_insert 20 (5 could not separate the methods there)
    "fixed10": [("viapoint", 40, 10), ("reach7", 40, 10), ("multi_viapoint", 40, 10), ("hole_insert", 40, 20)],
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
