"""The study commands (sweeps/blend_step.py, choose_knob.py, compare_k.py, relevance_map.py,
mi_study.py, figure1.py, mi_estimator.py, bench.py, bench_report.py, bench_default_run.py, and
every command of mjx_mips/commands) under a Ctrl-C or SIGTERM at any instant, their imports
included: one line ("interrupted"; mi_study's says its runs resume) and exit status 130, no
output and no temporary file left, a run in progress stopped resumable.
"""
from __future__ import annotations

import pathlib
import signal
import subprocess
import sys
import time

import pytest

from _builders import benchmark_records, tuning_root
from _cli import COMMANDS, ENV, STUDY_RESUME, alive, entries_under, interrupt, script, stderr_lines, tree_of


# --------------------------------------------------------------------------- Ctrl-C and SIGTERM


def test_sigterm_while_choose_knob_imports_is_one_line_and_status_130(tmp_path, startup):
    """The fast tier's representative of the study scripts: a SIGTERM during the imports (0.3 s
    after Python's start-up; they take ~2 s) is one line, status 130, and nothing is written.
    The full tier does the same to every other study script (test_an_interrupt_during_the_imports...)."""
    root, out = tuning_root(tmp_path / "runs"), tmp_path / "out"
    out.mkdir()
    status, lines = interrupt(tmp_path, startup, 0.3, "choose_knob", "--root", root, "--knobs", "pi2-h=10",
                              "--at", "2", "--out", out / "tuning.md")
    assert (status, lines) == (130, ["interrupted"])
    assert entries_under(out) == []


def _study_command(name: str, tmp_path: pathlib.Path, out: pathlib.Path) -> list:
    """A command line of each study script that works on (or outlasts) whatever it is given."""
    runs = tuning_root(tmp_path / "runs")
    return {
        "blend_step": ["--root", runs, "--checkpoints", tmp_path / "checkpoints", "--out", out / "blend_step.md"],
        "compare_k": ["--roots", runs, "--at", "2", "--out", out / "k_ranking.md"],
        "figure1": ["--K", 32, "--batch", 32, "--iterations", 2, "--seeds", 2, "--out", out],
        "mi_estimator": ["--reps", 2, "--out", out],
        "bench": ["--tasks", "viapoint", "--K", 8, "--cpu-K", 8, "--iter-K", 8, "--repeats", 1, "--out", out],
        "relevance_map": ["--task", "synthetic", "--batch", 8, "--iterations", 100000, "--runs", out / "runs",
                          "--out", out / "relevance.png"],
        "mi_study": ["--part", "fixed", "--task", "viapoint", "--only", "reward_em", "--seeds", 1,
                     "--iterations", 100000, "--out", out / "runs"],
        "mi_answer": ["--switch-root", runs, "--fixed-root", runs, "--out", out / "mi_answer"],
        "switch_timing": ["--root", runs, "--out", out / "switch_timing"],
        "bench_report": ["--json", benchmark_records(tmp_path / "benchmarks.json", 2), "--out", out],
        "bench_default_run": ["--out", out, "--run", "task=synthetic", "batch=8", "iterations=100000"],
    }[name]


@pytest.mark.slow
@pytest.mark.parametrize("name, sig", [("blend_step", "TERM"), ("compare_k", "INT"), ("figure1", "TERM"), ("mi_estimator", "TERM"),
                                       ("bench", "INT"), ("relevance_map", "TERM"), ("mi_study", "TERM"), ("mi_answer", "INT"),
                                       ("switch_timing", "TERM"), ("bench_report", "INT"), ("bench_default_run", "TERM")])
def test_an_interrupt_during_the_imports_is_one_line_and_status_130(tmp_path, startup, name, sig):
    """Each study script, SIGTERM (or SIGINT) 0.3 s after Python's start-up, in its imports (its
    own, or the lazy ones in main: relevance_map's and mi_study's of the run machinery): one line,
    status 130, nothing written. mi_study says it as sweeps/run.py does (its runs resume).
    Fast twin: test_sigterm_while_choose_knob_imports_is_one_line_and_status_130."""
    out = tmp_path / "out"
    out.mkdir()
    status, lines = interrupt(tmp_path, startup, 0.3, name, *_study_command(name, tmp_path, out), sig=getattr(signal, "SIG" + sig))
    assert (status, lines) == (130, [STUDY_RESUME if name == "mi_study" else "interrupted"])
    assert entries_under(out) == []


def _children(pid: int) -> list[int]:
    """The processes whose parent is pid (/proc/<p>/stat's fourth field)."""
    kids = []
    for stat in pathlib.Path("/proc").glob("[0-9]*/stat"):
        try:
            if int(stat.read_text().rpartition(")")[2].split()[1]) == pid:
                kids.append(int(stat.parent.name))
        except (OSError, ValueError, IndexError):
            pass
    return kids


@pytest.mark.slow
def test_bench_default_run_stops_its_run_with_it_and_leaves_nothing(tmp_path):
    """A SIGTERM to bench_default_run while its `python sweeps/run.py` child runs: the child is
    stopped (SIGTERM passed on; it is in a process group of its own, so a terminal's Ctrl-C
    reaches the parent alone, which passes it on the same way) and waited for, its temporary
    folders (compilation cache, runs) are removed, benchmarks.json is not written; one line,
    status 130. Fast twin: test_sigterm_while_choose_knob_imports_is_one_line_and_status_130."""
    out, tmp = tmp_path / "out", tmp_path / "tmp"
    out.mkdir()
    tmp.mkdir()
    proc = subprocess.Popen([sys.executable, script("bench_default_run"), "--out", str(out), "--run", "task=synthetic",
                             "batch=8", "iterations=1000000"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=dict(ENV, TMPDIR=str(tmp)), cwd=tmp_path)
    deadline, child = time.monotonic() + 120, None
    while child is None and time.monotonic() < deadline and proc.poll() is None:
        kids = _children(proc.pid)
        child = kids[0] if kids else None
        time.sleep(0.05)
    assert child is not None, proc.communicate(timeout=60)
    while not any(tmp.rglob("metrics.jsonl")) and time.monotonic() < deadline:  # the run is under way
        time.sleep(0.1)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=300)
    assert (proc.returncode, stderr_lines(err)) == (130, ["interrupted"])
    assert not alive(child)
    assert entries_under(tmp) == [] and entries_under(out) == []


@pytest.mark.slow
def test_mi_study_interrupted_in_a_run_stops_it_resumable_in_one_line(tmp_path):
    """mi_study runs sweeps/run.py's command lines in its own process (cli.main; no child): a
    SIGTERM while a run is under way stops it as it stops sweeps/run.py (one line, status 130,
    no summary, no temporary left) and the run folder is resumable.
    Fast twin: test_sigterm_while_choose_knob_imports_is_one_line_and_status_130."""
    out = tmp_path / "runs"
    proc = subprocess.Popen([sys.executable, script("mi_study"), "--part", "fixed", "--task", "viapoint", "--only", "reward_em",
                             "--seeds", "1", "--batch", "16", "--iterations", "100000", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=ENV, cwd=tmp_path)
    label = out / "viapoint" / "reward_em"
    deadline = time.monotonic() + 300
    while not (label / "seed0" / "checkpoint.npz").exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.1)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=300)
    assert (proc.returncode, stderr_lines(err)) == (130, [STUDY_RESUME]), err.decode()[-3000:]
    assert (label / "seed0" / "checkpoint.npz").exists() and not (label / "seed0" / "summary.json").exists()
    assert not list(out.rglob(".*.tmp*"))
    assert [p.name for p in label.glob("seed0.*")] == ["seed0.lock"]  # no staging or swapped-out folder, no owner


def _refused_after_parsing(name: str, tmp_path: pathlib.Path) -> list[str]:
    """A command line of `name` that its main refuses after its options parse (its input is refused)."""
    empty, runs = tmp_path / "empty", tuning_root(tmp_path / "runs")
    empty.mkdir(exist_ok=True)
    return [str(x) for x in {
        "tabulate": ["--root", empty, "--out", tmp_path / "o"], "compare_k": ["--roots", empty], "choose_knob": ["--root", empty, "--knobs", "a=1"],
        "switch_timing": ["--root", empty, "--out", tmp_path / "st"], "blend_step": ["--root", empty, "--out", tmp_path / "b.md"],
        "figure1": ["--K", 4, "--out", tmp_path / "f"], "mi_estimator": ["--reps", 1, "--out", tmp_path / "m"],
        "mi_study": ["--part", "fixed", "--configs", "nope", "--out", tmp_path / "r"],
        "mi_answer": ["--switch-root", runs, "--fixed-root", runs, "--out", tmp_path / "ma"],  # the fixed runs lack the reference
        "relevance_map": ["--run", empty, "--out", tmp_path / "x.png"], "export": [empty], "replay": [empty], "render": [empty],
        "pack": [empty],  # a folder without runs
        "bench": ["--tasks", "nope", "--out", tmp_path / "bench"], "bench_report": ["--json", tmp_path / "none.json", "--out", tmp_path / "br"],
        "bench_default_run": ["--out", tmp_path / "bd", "--run", "task=nope"],
        "precision": ["--tasks", "nope", "--out", tmp_path / "p.md"],
    }[name]]


@pytest.mark.parametrize("name", COMMANDS)
def test_an_interrupt_recorded_in_the_imports_is_the_only_thing_a_command_says(tmp_path, capsys, monkeypatch, name):
    """An interrupt the handler recorded during a lazy import (interrupts: raised by the next
    check) and then a refusal: main raises the interrupt's KeyboardInterrupt (run_main's one line,
    status 130) and prints nothing itself. mi_answer, interrupted in its imports, went on to the end
    and printed its refusal and then "interrupted"; every refusal is now common.fail's, which
    checks first."""
    import importlib
    import signal

    from mjx_mips.experiment import interrupts

    argv = _refused_after_parsing(name, tmp_path)
    module = importlib.import_module(f"mjx_mips.commands.{name}")
    assert module.main(argv) != 0, name  # refused, as it is uninterrupted
    capsys.readouterr()
    before = tree_of(tmp_path)
    monkeypatch.setattr(interrupts, "_received", [signal.SIGINT])
    with pytest.raises(KeyboardInterrupt):
        module.main(argv)
    assert capsys.readouterr().err == "" and tree_of(tmp_path) == before, name


def test_mi_answer_interrupted_in_its_imports_reads_no_run(tmp_path, capsys, monkeypatch):
    """mi_answer's runs are read after its imports: an interrupt recorded during them stops it
    there, before the first run is read (it read them all, then stopped before writing)."""
    import signal

    import mjx_mips.experiment.results
    from mjx_mips.commands import mi_answer
    from mjx_mips.experiment import interrupts

    runs = tuning_root(tmp_path / "runs")
    monkeypatch.setattr(mjx_mips.experiment.results, "load_runs", lambda *a, **k: pytest.fail("a run was read"))
    monkeypatch.setattr(interrupts, "_received", [signal.SIGINT])
    with pytest.raises(KeyboardInterrupt):
        mi_answer.main(["--switch-root", str(runs), "--fixed-root", str(runs), "--out", str(tmp_path / "out" / "mi_answer")])
    assert capsys.readouterr().err == "" and not (tmp_path / "out").exists()
