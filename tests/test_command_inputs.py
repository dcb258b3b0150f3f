"""The study commands' inputs and outputs checked before the work: an --out that cannot be
written or lies inside a run folder, an input that is not a regular file, a bad option, a metric
that is not a number: one line naming it and its status (2 bad input, 6 cannot write), nothing
written; --help is status 0 from main, never SystemExit.
"""
from __future__ import annotations

import os

import pytest

from _builders import benchmark_records, tuning_root
from _cli import COMMANDS, entries_under, stderr_lines


# --------------------------------------------------------------------------- an --out that cannot be written


def test_an_out_that_cannot_be_written_is_one_line_and_status_6_before_the_work(tmp_path, capsys):
    """A file where --out's folder goes: one line naming --out, status 6, nothing written; said
    before the work (no simulation, no benchmark is run for it)."""
    from mjx_mips.commands import (bench, bench_default_run, bench_report, blend_step, choose_knob, compare_k, figure1, mi_answer,
                                   mi_estimator, relevance_map, switch_timing)

    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder\n")
    runs = tuning_root(tmp_path / "runs")
    records = benchmark_records(tmp_path / "benchmarks.json", 2)
    inside, prefix = str(blocker / "x.md"), str(blocker / "x")
    cases = [
        (choose_knob, ["--root", str(runs), "--knobs", "pi2-h=10", "--at", "2", "--out", inside], f"--out={inside}"),
        (compare_k, ["--roots", str(runs), "--at", "2", "--out", inside], f"--out={inside}"),
        (blend_step, ["--root", str(runs), "--out", inside], f"--out={inside}"),
        (relevance_map, ["--run", str(runs), "--out", inside], f"--out={inside}"),
        (figure1, ["--out", str(blocker)], f"--out={blocker}"),
        (mi_estimator, ["--out", str(blocker)], f"--out={blocker}"),
        (bench, ["--tasks", "viapoint", "--out", str(blocker)], f"--out={blocker}"),
        (bench_default_run, ["--out", str(blocker)], f"--out={blocker}"),
        (bench_report, ["--json", str(records), "--out", str(blocker)], f"--out={blocker}"),
        (switch_timing, ["--root", str(runs), "--out", prefix], f"--out={prefix}"),
        (mi_answer, ["--switch-root", str(runs), "--fixed-root", str(runs), "--out", prefix], f"--out={prefix}"),
    ]
    for module, argv, named in cases:
        assert module.main(argv) == 6, module.__name__
        err = stderr_lines(capsys.readouterr().err)
        assert len(err) == 1 and err[0].startswith("error: cannot write") and named in err[0], (module.__name__, err)
    assert blocker.read_text() == "not a folder\n" and sorted(p.name for p in tmp_path.iterdir()) == ["a-file", "benchmarks.json", "runs"]


def test_an_out_inside_a_run_folder_is_one_line_and_status_2_and_the_run_is_left_alone(tmp_path, capsys):
    """Every command with an --out (export: tests/test_export.py): a file or folder inside a run folder (the run's own folder, a
    new folder in it, its kept checkpoints', through a link) is refused in one line naming it,
    status 2, before the work, and nothing is written there: a run's files are the run's."""
    import importlib

    runs = tuning_root(tmp_path / "runs")
    run = runs / "toy" / "pi2-h10" / "seed0"
    (run / "checkpoints").mkdir()
    link = tmp_path / "link"
    link.symlink_to(run)
    records = benchmark_records(tmp_path / "benchmarks.json", 2)
    before = {p: p.read_bytes() if p.is_file() else None for p in sorted(runs.rglob("*"))}
    cases = [
        ("tabulate", ["--root", runs, "--out", run]),
        ("choose_knob", ["--root", runs, "--knobs", "pi2-h=10", "--at", "2", "--out", run / "tuning.md"]),
        ("compare_k", ["--roots", runs, "--at", "2", "--out", link / "k.md"]),
        ("blend_step", ["--root", runs, "--out", run / "checkpoints" / "b.md"]),
        ("relevance_map", ["--run", run, "--out", run / "checkpoints" / "map.png"]),
        ("figure1", ["--out", run / "figures"]),
        ("mi_estimator", ["--out", link]),
        ("bench", ["--tasks", "viapoint", "--out", run]),
        ("bench_default_run", ["--out", run]),
        ("bench_report", ["--json", records, "--out", run]),
        ("switch_timing", ["--root", runs, "--out", run / "switch_timing"]),
        ("mi_answer", ["--switch-root", runs, "--fixed-root", runs, "--out", link / "mi_answer"]),
        ("replay", [run, "--out", run / "replay.md"]),
        ("render", [run, "--out", run / "frames"]),
    ]  # export reads its run first: tests/test_export.py's test_an_export_never_replaces_a_run_file
    for name, argv in cases:
        module = importlib.import_module(f"mjx_mips.commands.{name}")
        assert module.main([str(x) for x in argv]) == 2, name
        err = stderr_lines(capsys.readouterr().err)
        out = str(argv[-1])
        assert len(err) == 1 and err[0].startswith(f"error: --out={out}: "), (name, err)
        assert "is inside a run folder, whose files are the run's" in err[0], (name, err)
        assert {p: p.read_bytes() if p.is_file() else None for p in sorted(runs.rglob("*"))} == before, name
    # mi_study's --out is its runs' out=, refused as sweeps/run.py refuses it, --dry-run too
    from mjx_mips.commands import mi_study

    assert mi_study.main(["--part", "fixed", "--out", str(link), "--dry-run"]) == 2
    (line,) = stderr_lines(capsys.readouterr().err)
    assert line.startswith(f"error: --out='{link}': {run} (where {link} leads) is a run's folder"), line


def test_an_out_file_that_is_a_pipe_is_one_line_and_status_6_before_the_work(tmp_path, capsys):
    """check_file_out's commands (choose_knob, compare_k, blend_step, relevance_map): an --out
    naming a named pipe (or a device, as /dev/full) is refused before the work, and stays a pipe."""
    import stat

    from mjx_mips.commands import blend_step, choose_knob, compare_k, relevance_map

    runs, fifo = tuning_root(tmp_path / "runs"), tmp_path / "pipe"
    os.mkfifo(fifo)
    for module, argv in ((choose_knob, ["--root", runs, "--knobs", "pi2-h=10", "--at", "2"]), (compare_k, ["--roots", runs, "--at", "2"]),
                         (blend_step, ["--root", runs]), (relevance_map, ["--run", runs])):
        assert module.main([*map(str, argv), "--out", str(fifo)]) == 6, module.__name__
        assert stderr_lines(capsys.readouterr().err) == [
            f"error: cannot write --out={fifo}: it is not a regular file (a device, pipe or socket is never replaced)"], module.__name__
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)

def test_every_command_returns_its_status_for_help_never_systemexit(capsys):
    """main(["--help"]) prints the usage and returns 0, as main returns every refusal: argparse's
    exit was a SystemExit out of every command called from Python."""
    import importlib

    assert len(COMMANDS) == 18
    for name in COMMANDS:
        assert importlib.import_module(f"mjx_mips.commands.{name}").main(["--help"]) == 0, name
        captured = capsys.readouterr()
        assert captured.out.startswith("usage: ") and captured.err == "", name



BAD_OPTIONS = [  # (command, argv, its one line): a value of the wrong kind, out of range, nan, a name not offered
    ("mi_estimator", ["--reps", "x"], "error: argument --reps: 'x' is not an integer"),
    ("mi_estimator", ["--reps", "1"], "error: --reps=1: need at least 2 to measure a spread"),
    ("figure1", ["--epsilon", "nan"], "error: argument --epsilon: nan must be a finite number > 0"),
    ("figure1", ["--batch", "16"],
     "error: argument --batch: 16 must be >= 32 (the third table's n_bins = 16 variant needs 2 samples a bin)"),
    ("figure1", ["--seeds", "0"], "error: argument --seeds: 0 must be >= 1"),
    ("figure1", ["--data-seed", str(2**32)],
     "error: argument --data-seed: 4294967296 must be < 2**32 = 4294967296 (PRNGKey keeps 32 bits: it would repeat seed 0)"),
    ("bench", ["--skip", "gpu"], "error: --skip: gpu is not a part; choose from mjx,cpu,iteration,fused,em"),
    ("bench", ["--repeats", "0"], "error: argument --repeats: 0 must be >= 1"),
    ("bench", ["--method", "nope"], "error: --method='nope': choose from mi_em, reward_em, pi2, cmaes, mi_em_tempered, mi_em_blend, "
                                    "evosax, mi_em_mix, mi_em_cond"),
    ("mi_study", ["--part", "fixed"], "error: the following arguments are required: --out"),
    ("mi_study", ["--part", "fixed", "--out", "x", "--seeds", "-2"], "error: argument --seeds: -2 must be >= 1"),
    ("mi_study", ["--part", "fixed", "--out", "x", "--only", "nope", "--dry-run"],
     "error: --only: nope is not a label of --configs=main,controls; choose among mi_em_cond, mi_em_mix, mi_em_mix-max, reward_em, pi2, "
     "mi_em_blend, reward_em-min_std0.03, reward_em-min_std0.1, reward_em-min_std0.3, mi_em_mix-const0.25, mi_em_mix-const0.5, "
     "mi_em_mix-const0.75"),
    ("relevance_map", ["--seed", "1.5", "--out", "x.png"], "error: argument --seed: '1.5' is not an integer"),
    ("choose_knob", ["--root", ".", "--knobs", "a=1", "--at", "0"], "error: argument --at: 0 must be >= 1"),
    ("compare_k", [], "error: the following arguments are required: --roots"),
    ("mi_answer", ["--switch-root", "x"], "error: the following arguments are required: --fixed-root"),
    ("switch_timing", ["--nope"], "error: unrecognized arguments: --nope"),
    ("tabulate", ["--threshold", "x"], "error: argument --threshold: 'x' is not a number"),
    ("tabulate", ["--threshold", "1e-39"], "error: argument --threshold: 1e-39 must be >= 1.175494e-38 (float32's smallest normal "
                                           "number; less is 0 on the device)"),
    ("figure1", ["--epsilon", "1e39"], "error: argument --epsilon: 1e39 must be a number of float32's range (|value| <= 3.402823e+38)"),
    ("figure1", ["--epsilon", "1e-39"], "error: argument --epsilon: 1e-39 must be >= 1.175494e-38 (float32's smallest normal number; "
                                        "less is 0 on the device)"),
    # issue 46: every numeric option through the shared checks (precision --K was a ConfigError traceback), paths not empty
    ("precision", ["--K", "1"], "error: argument --K: 1 must be >= 2"),
    ("precision", ["--K", str(2**40)], f"error: argument --K: {2**40} must be an integer >= 2 and < 16777216"),
    ("bench", ["--K", "1024,1"], "error: argument --K: 1 must be >= 2"),
    ("bench", ["--iter-K", str(2**24)], "error: argument --iter-K: 16777216 must be an integer >= 2 and < 16777216"),
    ("relevance_map", ["--batch", "1", "--out", "x.png"], "error: argument --batch: 1 must be >= 2"),
    ("tabulate", ["--root", ""], "error: argument --root: '' is empty: name the folder or file to read"),
    ("compare_k", ["--roots", "a\nb"], "error: argument --roots: 'a\\nb' holds a control character (a newline, a tab, ...)"),
    ("pack", ["--all", " "], "error: argument --all: ' ' is empty: name the folder or file to read"),
    ("blend_step", ["--label"], "error: argument --label: expected one argument"),
    ("bench_report", ["--json"], "error: argument --json: expected one argument"),
    ("bench_default_run", ["--out"], "error: argument --out: expected one argument"),
]


@pytest.mark.parametrize("name, argv, line", BAD_OPTIONS, ids=[f"{n}-{i}" for i, (n, _, _) in enumerate(BAD_OPTIONS)])
def test_a_bad_option_of_a_study_command_is_one_line_and_status_2(tmp_path, capsys, monkeypatch, name, argv, line):
    """argparse's own errors (a usage block, then the line) are one line too, said before any
    work: nothing is written (the working directory is an empty folder)."""
    import importlib

    monkeypatch.chdir(tmp_path)
    assert importlib.import_module(f"mjx_mips.commands.{name}").main(argv) == 2
    assert stderr_lines(capsys.readouterr().err) == [line]
    assert entries_under(tmp_path) == []


def test_a_metric_that_is_not_a_number_is_one_line_and_status_2(tmp_path, capsys):
    """tabulate's and compare_k's --metric names a column the tables average: task or label are
    columns of the runs too, but text (it used to end in a traceback, exit 1)."""
    from mjx_mips.commands import compare_k, tabulate

    runs = tuning_root(tmp_path / "runs")
    for module, argv in ((tabulate, ["--root", str(runs), "--at", "2", "--out", str(tmp_path / "t")]),
                         (compare_k, ["--roots", str(runs), "--at", "2"])):
        for metric in ("task", "label"):
            assert module.main([*argv, "--metric", metric]) == 2, (module.__name__, metric)
            err = stderr_lines(capsys.readouterr().err)
            assert len(err) == 1 and err[0].startswith(f"error: --metric={metric!r}: the runs have ") and "mean_traj_reward" in err[0], err
    assert not (tmp_path / "t").exists()


def test_an_input_file_that_is_not_a_regular_one_is_one_line_and_status_2(tmp_path, capsys):
    """The files the benchmark commands read (bench_report's --json and --extra, the benchmarks.json
    in bench's and bench_default_run's --out) are refused in one line, status 2, before any work,
    where they are not regular files or are larger than such a file is (common.read_input): a
    named pipe blocked bench_report forever, /dev/zero was read until memory ran out."""
    from mjx_mips.commands import bench, bench_default_run, bench_report
    from mjx_mips.commands.common import MAX_INPUT_BYTES

    fifo, big, out = tmp_path / "pipe.json", tmp_path / "big.json", tmp_path / "out"
    os.mkfifo(fifo)
    with open(big, "wb") as f:
        f.truncate(MAX_INPUT_BYTES + 1)  # sparse: nothing on disk, refused from its size
    records = benchmark_records(tmp_path / "one.json", 1)
    not_regular = "not a regular file (a pipe, device or socket is never read)"
    cases = [
        (bench_report, ["--json", str(fifo), "--out", str(out)], f"error: {fifo}: {not_regular}"),
        (bench_report, ["--json", "/dev/zero", "--out", str(out)], f"error: /dev/zero: {not_regular}"),
        (bench_report, ["--json", str(big), "--out", str(out)],
         f"error: {big}: larger than {MAX_INPUT_BYTES} bytes, more than a file of its kind holds"),
        (bench_report, ["--json", str(records), "--extra", str(fifo), "--out", str(out)], f"error: --extra {fifo}: {not_regular}"),
        (bench_report, ["--json", str(records), "--extra", "/dev/zero", "--out", str(out)], f"error: --extra /dev/zero: {not_regular}"),
    ]
    for module, argv, line in cases:
        assert module.main(argv) == 2, argv
        assert stderr_lines(capsys.readouterr().err) == [line], argv
    held = tmp_path / "held"
    held.mkdir()
    os.mkfifo(held / "benchmarks.json")
    for module, argv in ((bench, ["--tasks", "viapoint", "--out", str(held)]), (bench_default_run, ["--out", str(held)])):
        assert module.main(argv) == 2, module.__name__
        assert stderr_lines(capsys.readouterr().err) == [f"error: {held / 'benchmarks.json'}: {not_regular}"]
    assert not out.exists() and sorted(p.name for p in held.iterdir()) == ["benchmarks.json"]
