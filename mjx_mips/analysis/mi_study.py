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
    # the Franka Panda tasks (results/mi_weighting_panda.md): the goal switch at 100 (130 iterations:
    # 30 after it, twice the 15 the target counts), the reach and the push as fixed tasks
    "panda_switch": [("panda_switch100", 130, 10)],
    "panda_fixed": [("panda_reach", 40, 10), ("panda_push", 60, 10)],
}


def command_lines(part: str, out: str, batch: int, configs: list[str], only: list[str] | None = None,
                  iterations: int | None = None, seeds: int | None = None, task: str | None = None,
                  apart: bool = False, first_seed: int = 0) -> list[list[str]]:
    """The sweeps/run.py argument lists of one part (iterations, seeds: instead of the part's, for a
    quick try; task: that one of the part's tasks alone; apart: each seed a program of its own,
    seed=0,...,S-1 n_seeds=1, instead of the S seeds as one program; first_seed: seeds
    first_seed .. first_seed + S - 1 instead of 0 .. S - 1, fresh ones for a confirmation)."""
    from mjx_mips.tasks import switch_iteration

    lines = []
    for tasks, its, n in PARTS[part]:
        if task is not None and task != tasks:
            continue
        iterations_, seeds_ = iterations or its, seeds or n
        for group in configs:
            for label, overrides in CONFIGS[group]:
                if only and label not in only:
                    continue
                # a switch task's runs keep their checkpoints (the one at the switch survives the pruning)
                switch = switch_iteration(tasks) is not None
                seeds_here = range(first_seed, first_seed + seeds_)
                seeding = ([f"seed={','.join(map(str, seeds_here))}", "n_seeds=1"] if apart
                           else [f"seed={first_seed}", f"n_seeds={seeds_}"])
                line = ["-m", f"task={tasks}", *overrides, f"label={label}", *seeding, f"batch={batch}",
                        f"iterations={iterations_}", f"out={out}", "progress=false"]
                lines.append(line + (["keep_checkpoints=true"] if switch else []))
    return lines


def prune_kept_checkpoints(runs) -> int:
    """Delete the kept checkpoints of the study's finished switch runs but the one at the switch,
    and nothing else. runs: the one-seed Experiments of the study's command lines (each
    `Experiment.seeds()`), so that only the folders <out>/<task>/<label>/seed<k> this study
    writes are looked at, never a user's runs beside them. A folder is pruned only where it is
    the study's (`study_checkpoints`: reached from out= without a symbolic link, checked whole,
    its configuration the run's own) and every file of its checkpoints/ is a kept checkpoint of
    that run; anything else raises Damaged (one line) before anything is deleted.
    -> files deleted."""
    doomed = [f for exp in runs for f in study_checkpoints(exp)]
    for f in doomed:
        f.unlink()
    return len(doomed)


def study_checkpoints(exp) -> list[pathlib.Path]:
    """The kept checkpoints but the one at the switch of exp's run (a one-seed Experiment of the
    study), if it is a finished switch run with kept checkpoints; [] where there is nothing to
    prune (not a switch task, no keep_checkpoints, not finished). Deletes nothing. Raises
    Damaged (one line, nothing deleted) where the folder is not recognised as that run's: a
    symbolic link on its way from out= (its target is another root's, or the user's), a run
    folder that does not add up (`store.read_run`) or holds another configuration, a file in
    its checkpoints/ that is not a checkpoint it<iteration>.npz of this run."""
    import os
    import re

    from mjx_mips.experiment.config import identity_of
    from mjx_mips.experiment.store import KEPT_CHECKPOINTS, Damaged, check_checkpoint, read_checkpoint, read_run
    from mjx_mips.tasks import switch_iteration

    S = switch_iteration(exp.run.task)
    if S is None or not exp.run.keep_checkpoints:
        return []
    folder = unlinked_folder(exp)
    if not (folder / "summary.json").is_file():
        return []  # not finished (or never run): its kept checkpoints stay until it is
    files = read_run(folder)
    if identity_of(files.config) != exp.identity():
        raise Damaged(f"{folder} holds a run of another configuration than the study's {exp.name}: not pruned, nothing deleted")
    kept = folder / KEPT_CHECKPOINTS
    if not os.path.lexists(kept):
        return []
    if kept.is_symlink() or not kept.is_dir():
        raise Damaged(f"{kept} is not the run's own folder of kept checkpoints (a link or a file): nothing deleted")
    doomed = []
    for f in sorted(kept.iterdir()):
        match = re.fullmatch(r"it(\d+)\.npz", f.name)  # store.kept_checkpoint_name's
        why = "it<iteration>.npz, a file" if match is None or f.is_symlink() or not f.is_file() else None
        if why is None:
            try:
                ckpt = check_checkpoint(read_checkpoint(f), files.config, f)  # this run's, whole
                if ckpt.iteration != int(match[1]):
                    why = f"it holds iteration {ckpt.iteration}"
            except Damaged as e:
                why = str(e).splitlines()[0].removeprefix(f"{f} ").removesuffix("; overwrite=true starts this run again")
        if why is not None:
            raise Damaged(f"{f} is no kept checkpoint of the study's run {exp.name} ({why}): the study deletes only what "
                          "it made; nothing deleted")
        if ckpt.iteration != S:
            doomed.append(f)
    return doomed


def unlinked_folder(exp) -> pathlib.Path:
    """exp's run folder <out>/<task>/<label>/seed<k>, checked to be reached from out= without a
    symbolic link (out= itself may be one: the user named it): a link there leads into another
    root, whose files are not the study's to delete. Raises Damaged."""
    import os

    from mjx_mips.experiment.store import Damaged

    path = pathlib.Path(exp.run.out)
    for part in pathlib.Path(exp.name).parts:
        path = path / part
        if path.is_symlink():
            raise Damaged(f"{path} is a symbolic link (to {os.readlink(path)}): the study prunes only the run folders it "
                          f"made under out={exp.run.out}, never through a link; nothing deleted")
    return path
