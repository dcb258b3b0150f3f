"""sweeps/mi_study.py: it deletes only what it made (the kept checkpoints of its own finished
runs), its dry run prints only lines that would run, shell-quoted, and every switch task's runs
keep their checkpoints whatever the part.
"""
from __future__ import annotations

import re
import pathlib


from _cli import stderr_lines, tree_of


# --------------------------------------------------------------------------- mi_study deletes only what it made


def _study(out: pathlib.Path, task: str, *more) -> list[str]:
    """mi_study's quick try of reward_em on one early-switch task (S = 20 or 50), 25 iterations of K = 8."""
    return ["--part", "switch_early", "--task", task, "--only", "reward_em", "--configs", "main", "--iterations", "25",
            "--batch", "8", *more, "--out", str(out)]


def test_mi_study_prunes_only_its_own_runs_and_stops_at_what_it_did_not_make(tmp_path, capsys, fake):
    """mi_study deletes the kept checkpoints of its own finished switch runs but the one at the
    switch, and nothing else: beside them under --out a user's finished switch run with kept
    checkpoints (and a notes file), a link into another root holding a run of the study's
    configuration, and a folder named like no task are byte-identical after every call, the
    study's runs refused (batch=1: status 2), run, or stopped (status 5, one line, before any run)
    at a link on their way or a file in their checkpoints/ that they did not write. It used to
    walk every */*/seed*/checkpoints under --out, through links, and empty them."""
    from mjx_mips.commands import mi_study
    from mjx_mips.experiment import cli

    out, other = tmp_path / "runs", tmp_path / "other"
    made = ["batch=8", "iterations=25", "keep_checkpoints=true", "progress=false", "method=reward_em"]
    assert cli.main(["task=viapoint_switch", "label=mine", *made, f"out={out}"]) == 0  # the user's own
    (out / "viapoint_switch" / "mine" / "seed0" / "checkpoints" / "notes.txt").write_text("mine\n")
    assert cli.main(["task=viapoint_switch50", "label=reward_em", *made, f"out={other}"]) == 0
    (out / "viapoint_switch50").symlink_to(other / "viapoint_switch50")
    foreign = out / "not_a_task" / "reward_em" / "seed0" / "checkpoints"
    foreign.mkdir(parents=True)
    (foreign / "it00001.npz").write_bytes(b"not mine to delete")
    capsys.readouterr()
    before = tree_of(tmp_path)

    # every run refused (batch=1 is no batch, refused as run.py's batch= is): one line, nothing ran, nothing deleted
    assert mi_study.main(_study(out, "viapoint_switch", "--seeds", "1")[:-4] + ["--batch", "1", "--out", str(out)]) == 2
    assert stderr_lines(capsys.readouterr().err) == ["error: argument --batch: 1 must be >= 2"]
    assert tree_of(tmp_path) == before

    # the study's run folder reached through a link into another root: stopped before any run
    assert mi_study.main(_study(out, "viapoint_switch50", "--seeds", "1")) == 5
    assert stderr_lines(capsys.readouterr().err) == [
        f"error: {out / 'viapoint_switch50'} is a symbolic link (to {other / 'viapoint_switch50'}): the study prunes only "
        f"the run folders it made under out={out}, never through a link; nothing deleted"]
    assert tree_of(tmp_path) == before

    # the study's own runs: made, and pruned to the checkpoint at the switch
    assert mi_study.main(_study(out, "viapoint_switch", "--seeds", "2")) == 0
    said = capsys.readouterr().out.splitlines()  # each line's time and compile time, then the study's
    line_s, line_c = map(float, re.fullmatch(r"== ([0-9.]+) s \(compile ([0-9.]+) s\), status 0", said[-2]).groups())
    whole = re.fullmatch(r"== the study \(1 command lines\): ([0-9.]+) s, of which ([0-9.]+) s compiling \(\d+ %\), status 0",
                         said[-1])
    assert 0 < line_c < line_s <= float(whole[1]) and float(whole[2]) == line_c, said
    study = out / "viapoint_switch" / "reward_em"
    for seed in (0, 1):
        assert [f.name for f in (study / f"seed{seed}" / "checkpoints").iterdir()] == ["it00020.npz"]
    mine = {k: v for k, v in tree_of(tmp_path).items() if not k.startswith(("runs/viapoint_switch/reward_em", "runs/multirun.yaml"))}
    assert mine == before

    # a file the study did not write in its own run's checkpoints/: one line, status 5, nothing deleted
    (study / "seed1" / "checkpoints" / "it00010.npz").write_bytes((out / "viapoint_switch" / "mine" / "seed0" / "checkpoints"
                                                                  / "it00010.npz").read_bytes())  # another run's
    (study / "seed0" / "checkpoints" / "notes.txt").write_text("mine too\n")
    capsys.readouterr()
    now = tree_of(tmp_path)
    assert mi_study.main(_study(out, "viapoint_switch", "--seeds", "2")) == 5
    (line,) = stderr_lines(capsys.readouterr().err)
    assert line == (f"error: {study / 'seed0' / 'checkpoints' / 'notes.txt'} is no kept checkpoint of the study's run "
                    "viapoint_switch/reward_em/seed0 (it<iteration>.npz, a file): the study deletes only what it made; nothing deleted")
    (study / "seed0" / "checkpoints" / "notes.txt").unlink()
    assert mi_study.main(_study(out, "viapoint_switch", "--seeds", "2")) == 5
    (line,) = stderr_lines(capsys.readouterr().err)
    assert line.startswith(f"error: {study / 'seed1' / 'checkpoints' / 'it00010.npz'} is no kept checkpoint of the study's run "
                           "viapoint_switch/reward_em/seed1 (was written by another configuration (seed=0->1; "), line
    (study / "seed0" / "checkpoints" / "notes.txt").write_text("mine too\n")
    assert tree_of(tmp_path) == now


def test_mi_study_dry_run_prints_only_lines_that_would_run_shell_quoted(tmp_path, capsys):
    """--dry-run checks every line as sweeps/run.py would (a first seed whose last is past 2**32,
    an --out with spaces at its ends, a newline or a comma, which Hydra reads as another path or
    two) and refuses in one line instead of printing lines every run would refuse; a selection
    of no run is refused too; what it prints, the shell reads back as the lines themselves."""
    import shlex

    from mjx_mips.analysis.mi_study import command_lines
    from mjx_mips.commands import mi_study

    out = str(tmp_path / "my runs")
    assert mi_study.main(["--part", "fixed", "--task", "viapoint", "--configs", "confirm", "--dry-run", "--out", out]) == 0
    printed = capsys.readouterr().out.splitlines()
    lines = command_lines("fixed", out, 256, ["confirm"], task="viapoint")
    assert [shlex.split(x) for x in printed] == [["python", "sweeps/run.py", *line] for line in lines] and len(lines) == 1
    refused = [
        (["--out", str(tmp_path / "x "), "--task", "viapoint"], f"error: --out='{tmp_path / 'x '}': must be a path without spaces at its start or end"),
        (["--out", f"{tmp_path}/a\nb", "--task", "viapoint"], "must be a path without control characters (newline, tab, ...)"),
        (["--out", f"{tmp_path}/a,b", "--task", "viapoint"], "choose an --out without Hydra's special characters"),
        (["--out", out, "--task", "viapoint", "--first-seed", str(2**32 - 1), "--seeds", "2"],
         "would be refused: n_seeds=2: seed + n_seeds must stay below 4294967296"),
        (["--out", out, "--configs", ""], "error: --configs='': name one or more of main, controls, confirm, tested, compared, comma-separated"),
        (["--out", out, "--configs", ","], "error: --configs=',': name one or more of main, controls, confirm, tested, compared, comma-separated"),
    ]
    for argv, needle in refused:
        assert mi_study.main(["--part", "fixed", "--dry-run", *argv]) == 2, argv
        captured = capsys.readouterr()
        (line,) = stderr_lines(captured.err)
        assert needle in line and captured.out == "", (argv, line)
    assert not any(tmp_path.iterdir())


def test_mi_study_keeps_the_checkpoints_of_every_switch_tasks_runs_whatever_its_part():
    """A switch task's lines keep their checkpoints (the one at the switch is what mi_answer's
    self-update reads), the Panda's part panda_switch too, whose name does not start with
    "switch"; a fixed task's lines keep none."""
    from mjx_mips.analysis.mi_study import PARTS, command_lines
    from mjx_mips.tasks import switch_iteration

    for part, tasks in PARTS.items():
        for line, (task, _, _) in zip(command_lines(part, "/tmp/x", 256, ["main"]), [t for t in tasks for _ in range(6)]):
            assert f"task={task}" in line
            assert ("keep_checkpoints=true" in line) == (switch_iteration(task) is not None), (part, task)
