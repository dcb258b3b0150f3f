"""The study scripts (sweeps/blend_step.py, choose_knob.py, compare_k.py, relevance_map.py,
mi_study.py, figure1.py, mi_estimator.py, bench.py, bench_report.py, bench_default_run.py) under
the user commands' contract (sweeps/tabulate.py's), with real processes:

- a Ctrl-C or SIGTERM at any instant, their imports included, is one line ("interrupted") and
  exit status 130, and leaves no output and no temporary file;
- every output is renamed into place whole: a SIGKILL at any write (tests/_kill_at_write.py, at
  the worst instant: the temporary written, not yet renamed) leaves each output file with its
  old bytes or its complete new ones, and the same command run again writes the new outputs and
  removes the dead temporary; the user commands tabulate.py, switch_timing.py and export.py too;
- an --out that cannot be written is one line naming it and status 6, before the work.
"""
from __future__ import annotations

import json
import os
import re
import pathlib
import shutil
import signal
import subprocess
import sys
import time

import pytest

from _cli import ENV, ROOT, alive, signal_after_start, skip_only_without_gl, stderr_lines
from _builders import write_metrics_run

HERE = pathlib.Path(__file__).resolve().parent
KILL_AT_WRITE = HERE / "_kill_at_write.py"
STUDY_RESUME = "interrupted; rerun the same command to resume"  # mi_study's line, sweeps/run.py's


def script(name: str) -> str:
    return str(ROOT / "sweeps" / f"{name}.py")


def _entries(folder: pathlib.Path) -> list[str]:
    """Everything under folder (hidden files, i.e. temporaries, included), relative; [] if it is not there."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*")) if folder.exists() else []


def _tree(root: pathlib.Path) -> dict[str, bytes | str | None]:
    """Everything under root, links not followed: a file's bytes, a link's target ("-> target"),
    None for a folder, by path relative to root."""
    out = {}
    for folder, dirs, files in os.walk(root):
        for name in dirs + files:
            path = pathlib.Path(folder, name)
            key = str(path.relative_to(root))
            out[key] = f"-> {os.readlink(path)}" if path.is_symlink() else (None if path.is_dir() else path.read_bytes())
    return out


def _temporaries(folder: pathlib.Path) -> list[str]:
    return sorted(p.name for p in folder.glob(".*.tmp*"))


# --------------------------------------------------------------------------- inputs, made up


def tuning_root(root: pathlib.Path, shift: float = 0.0) -> pathlib.Path:
    """Runs of two values of pi2's h on one task, two seeds, three iterations (choose_knob,
    compare_k); shift moves every reward (another input, other outputs)."""
    for label, final in (("pi2-h3", -0.5), ("pi2-h10", -0.3)):
        for seed in (0, 1):
            r = final + shift + 0.01 * seed
            write_metrics_run(root, "toy", label, seed, [-1.0, r - 0.1, r], [0.0, 0.2, 0.4 + 0.1 * seed])
    return root


def tabulate_root(root: pathlib.Path, seeds: int) -> pathlib.Path:
    """tests/test_tabulate.py's kind of run folders: two labels of one task, `seeds` seeds."""
    for seed in range(seeds):
        write_metrics_run(root, "toy", "a", seed, [0.0, 1.0 + seed, 4.0 + seed], [0.0, 0.1 * seed, 0.2 + 0.3 * seed])
    write_metrics_run(root, "toy", "b", 0, [-1.0, -1.0, -1.0], [0.0, 0.0, 0.0])
    return root


def switch_root(root: pathlib.Path, late: int) -> pathlib.Path:
    """Finished runs of viapoint_switch (the goal counts from iteration 20), 24 iterations, two
    labels of two seeds, the mean succeeding again `late` iterations into the switch (one seed of
    "m" never); no checkpoints at the switch (switch_timing leaves the end points out)."""
    import yaml

    S, n = 20, 24
    for label, firsts in (("reward_em", [S + late, S + late + 1]), ("m", [S + 1, None])):
        for seed, first in enumerate(firsts):
            folder = root / "viapoint_switch" / label / f"seed{seed}"
            folder.mkdir(parents=True)
            rows = []
            for i in range(n):
                ok = i < S or (first is not None and i >= first)
                rows.append({"iteration": i, "rollouts": 8 * (i + 1), "mean_traj_reward": float(ok) - 1.0,
                             "mean_traj_success": float(ok), "success_rate": 0.6 if ok else 0.4})
            (folder / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
            (folder / "config.yaml").write_text(yaml.safe_dump(
                {"task": "viapoint_switch", "seed": seed, "batch": 8, "iterations": n, "method": {"name": label}}))
    return root


def benchmark_records(path: pathlib.Path, n: int) -> pathlib.Path:
    """The first n records of results/benchmarks.json (as sweeps/bench.py wrote them), as a file."""
    path.write_text(json.dumps(json.loads((ROOT / "results" / "benchmarks.json").read_text())[:n], indent=1) + "\n")
    return path


# --------------------------------------------------------------------------- Ctrl-C and SIGTERM


def interrupt(cwd: pathlib.Path, startup: float, delay: float, name: str, *args, sig=signal.SIGTERM,
              env=ENV) -> tuple[int, list[str]]:
    """Start `python sweeps/<name>.py args`, send it sig `delay` seconds after its first statement
    (_cli.signal_after_start). -> (status, stderr lines)."""
    return signal_after_start(lambda: subprocess.Popen([sys.executable, script(name), *map(str, args)], stdout=subprocess.PIPE,
                                                       stderr=subprocess.PIPE, env=env, cwd=cwd), sig, delay, startup)


def test_sigterm_while_choose_knob_imports_is_one_line_and_status_130(tmp_path, startup):
    """The fast tier's representative of the study scripts: a SIGTERM during the imports (0.3 s
    after Python's start-up; they take ~2 s) is one line, status 130, and nothing is written.
    The full tier does the same to every other study script (test_an_interrupt_during_the_imports...)."""
    root, out = tuning_root(tmp_path / "runs"), tmp_path / "out"
    out.mkdir()
    status, lines = interrupt(tmp_path, startup, 0.3, "choose_knob", "--root", root, "--knobs", "pi2-h=10",
                              "--at", "2", "--out", out / "tuning.md")
    assert (status, lines) == (130, ["interrupted"])
    assert _entries(out) == []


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
    assert _entries(out) == []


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
    assert _entries(tmp) == [] and _entries(out) == []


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


# --------------------------------------------------------------------------- a kill at each write


# JAX's persistent compilation cache, the session's (conftest.py): a command that does not turn it
# on itself (export.py) then compiles its programs once for all its processes here
CACHED = dict(ENV, JAX_COMPILATION_CACHE_DIR=ENV["MJX_MIPS_CACHE"]) if "MJX_MIPS_CACHE" in ENV else ENV


def run(argv: list, cwd: pathlib.Path, kill_at: int | None = None) -> subprocess.CompletedProcess:
    """`python <argv>` (argv[0] a script), or under tests/_kill_at_write.py, SIGKILLed at its kill_at-th write."""
    harness = [str(KILL_AT_WRITE), "--nth", str(kill_at), "--"] if kill_at else []
    return subprocess.run([sys.executable, *harness, *map(str, argv)], capture_output=True, text=True, env=CACHED, cwd=cwd,
                          timeout=600)


def _outputs(folder: pathlib.Path) -> dict[str, bytes]:
    """The outputs in folder: its files but temporaries (hidden) and lock files (benchmarks.json.lock)."""
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())
            if p.is_file() and not p.name.startswith(".") and p.suffix != ".lock"}


def check_kill_at_writes(tmp_path: pathlib.Path, command, writes: list[int], timed: bool = False) -> None:
    """command(out, version) -> a script's command line (the script first) writing into the
    folder out alone, from the "old" input or the "new" one. For each write n in writes: over
    the old outputs, the new command SIGKILLed at its n-th write (its temporary written, not
    renamed) leaves each output with its old bytes or its whole new ones (never torn) and the
    dead temporary, whole too; the command run again then writes every new output and leaves
    no temporary. timed: the outputs say how long they took ("(cpu, 62 s)"), which is compared
    as "<n> s"."""
    if timed:
        import re

        untimed = lambda outputs: {k: re.sub(rb"\b\d+ s\b", b"<n> s", v) for k, v in outputs.items()}  # noqa: E731
    else:
        untimed = lambda outputs: outputs  # noqa: E731
    old = tmp_path / "old"
    old.mkdir()
    r = run(command(old, "old"), tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    before = untimed(_outputs(old))
    assert before and not _temporaries(old)
    for n in writes:
        out = tmp_path / f"kill{n}"
        shutil.copytree(old, out)
        r = run(command(out, "new"), tmp_path, kill_at=n)
        assert r.returncode == -signal.SIGKILL, (n, r.returncode, r.stderr[-3000:])
        killed, (dead,) = untimed(_outputs(out)), _temporaries(out)
        dead_bytes = untimed({dead: (out / dead).read_bytes()})[dead]
        r = run(command(out, "new"), tmp_path)
        assert r.returncode == 0, r.stderr[-3000:]
        after = untimed(_outputs(out))
        assert not _temporaries(out), n  # the dead writer's temporary removed
        assert set(killed) == set(after) == set(before), n
        assert [k for k in before if before[k] == after[k]] == [], n  # old and new differ everywhere: the checks say something
        for name in before:
            assert killed[name] in (before[name], after[name]), (n, name)  # never torn
        target = dead[1:].rsplit(".tmp", 1)[0]
        assert killed[target] == before[target], n  # the killed write left its file as it was
        assert dead_bytes == after[target], n  # the temporary held the whole new file
        written = [k for k in before if killed[k] == after[k]]
        assert len(written) == n - 1, (n, written)  # the writes before it landed, whole


def test_choose_knob_killed_at_its_write_leaves_the_old_table(tmp_path):
    """The fast tier's kill at a write: choose_knob's one file (--out), old or new. The earlier
    and the later run are in this process (the same main), the killed one is a real process.
    The full tier kills the other commands at each of their writes."""
    from mjx_mips.commands import choose_knob

    root, out = tuning_root(tmp_path / "runs"), tmp_path / "out"
    out.mkdir()
    argv = lambda header: ["--root", root, "--knobs", "pi2-h=10", "--at", "2", "--header", header, "--out", out / "tuning.md"]  # noqa: E731
    assert choose_knob.main([str(x) for x in argv("old")]) == 0
    old = (out / "tuning.md").read_bytes()
    r = run([script("choose_knob"), *argv("new")], tmp_path, kill_at=1)
    assert r.returncode == -signal.SIGKILL, r.stderr[-3000:]
    (dead,) = _temporaries(out)
    assert dead.startswith(".tuning.md.tmp") and (out / "tuning.md").read_bytes() == old
    assert choose_knob.main([str(x) for x in argv("new")]) == 0
    new = (out / "tuning.md").read_bytes()
    assert new != old and new.replace(b"\n\nnew\n\n", b"\n\nold\n\n") == old
    assert (out / dead).exists() is False and _temporaries(out) == []
    assert sorted(p.name for p in out.iterdir()) == ["tuning.md"]


@pytest.mark.slow
def test_tabulate_killed_at_each_write(tmp_path):
    """tabulate.py: a task's .md, then its .png. Fast twin: test_choose_knob_killed_at_its_write_leaves_the_old_table."""
    roots = {"old": tabulate_root(tmp_path / "old_runs", 2), "new": tabulate_root(tmp_path / "new_runs", 3)}
    check_kill_at_writes(tmp_path, lambda out, v: [script("tabulate"), "--root", roots[v], "--at", "2", "--header", v, "--out", out],
                         [1, 2])


@pytest.mark.slow
def test_switch_timing_killed_at_each_write(tmp_path):
    """switch_timing.py (it binds atomic_write at import time): <out>.md, then <out>.png.
    Fast twin: test_choose_knob_killed_at_its_write_leaves_the_old_table."""
    roots = {"old": switch_root(tmp_path / "old_runs", 2), "new": switch_root(tmp_path / "new_runs", 3)}
    check_kill_at_writes(tmp_path, lambda out, v: [script("switch_timing"), "--root", roots[v], "--checkpoints", tmp_path / "none",
                                                   "--header", v, "--out", out / "switch_timing"], [1, 2])


@pytest.mark.slow
def test_compare_k_killed_at_its_write(tmp_path):
    """Fast twin: test_choose_knob_killed_at_its_write_leaves_the_old_table."""
    roots = {"old": tuning_root(tmp_path / "old_runs"), "new": tuning_root(tmp_path / "new_runs", 0.05)}
    check_kill_at_writes(tmp_path, lambda out, v: [script("compare_k"), "--roots", roots[v], "--at", "2", "--out", out / "k.md"], [1])


@pytest.mark.slow
def test_bench_report_killed_at_each_write(tmp_path):
    """bench_report.py: benchmarks.png, then benchmarks.md. Fast twin: test_choose_knob_killed_at_its_write_leaves_the_old_table."""
    records = {"old": benchmark_records(tmp_path / "old.json", 3), "new": benchmark_records(tmp_path / "new.json", 6)}
    check_kill_at_writes(tmp_path, lambda out, v: [script("bench_report"), "--json", records[v], "--out", out], [1, 2])


@pytest.mark.slow
def test_export_csv_killed_at_each_write(tmp_path):
    """export.py --format csv: the table (.csv), then its sidecar (.json), each old or new. A kill
    at the second write leaves the new table beside the old sidecar (each whole, the pair not
    matching) until the command is run again. Fast twin: test_choose_knob_killed_at_its_write_leaves_the_old_table."""
    from _builders import fabricate_run

    folder = fabricate_run(tmp_path / "runs", "viapoint")
    seed = {"old": 1, "new": 2}
    check_kill_at_writes(tmp_path, lambda out, v: [script("export"), folder, "--samples", 7, "--seed", seed[v], "--format", "csv",
                                                   "--out", out / "motion"], [1, 2])
    # the pair such a kill leaves is told apart: the old sidecar names another table's digest
    import hashlib

    out = tmp_path / "paired"
    out.mkdir()
    argv = lambda v: [script("export"), folder, "--samples", 7, "--seed", seed[v], "--format", "csv", "--out", out / "motion"]  # noqa: E731
    assert run(argv("old"), tmp_path).returncode == 0
    assert run(argv("new"), tmp_path, kill_at=2).returncode == -signal.SIGKILL
    digest = lambda: hashlib.sha256((out / "motion.csv").read_bytes()).hexdigest()  # noqa: E731
    assert json.loads((out / "motion.json").read_text())["csv_sha256"] != digest()
    assert run(argv("new"), tmp_path).returncode == 0
    assert json.loads((out / "motion.json").read_text())["csv_sha256"] == digest()


def answer_roots(root: pathlib.Path, m_first: int, batch: int = 8) -> dict[str, pathlib.Path]:
    """Finished runs of mi_answer's study at K = batch, made up: viapoint_switch100 and 200
    (reward_em and "m", four seeds each, re-succeeding 2 to 30 iterations after the switch) and
    the fixed tasks viapoint and reach7 (the same labels, two seeds, the mean succeeding from
    iteration 5, and m_first for "m"). -> {"switch": root, "fixed": root}."""
    import yaml

    def write(part, task, label, seed, rows):
        folder = root / part / task / label / f"seed{seed}"
        folder.mkdir(parents=True)
        (folder / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
        (folder / "config.yaml").write_text(yaml.safe_dump(
            {"task": task, "seed": seed, "batch": batch, "iterations": len(rows), "method": {"name": label}}))

    for label, after in (("reward_em", [3, 20, 8, 12]), ("m", [2, 4, 6, 30])):
        for S in (100, 200):
            for seed, n in enumerate(after):
                write("switch", f"viapoint_switch{S}", label, seed, [
                    {"iteration": i, "rollouts": batch * (i + 1), "mean_traj_reward": 0.0, "success_rate": 0.8,
                     "mean_traj_success": float(i < S or i >= S + n - 1)} for i in range(S + 25)])
        for task in ("viapoint", "reach7"):
            for seed in range(2):
                first = 5 if label == "reward_em" else m_first
                write("fixed", task, label, seed, [
                    {"iteration": i, "rollouts": batch * (i + 1), "mean_traj_reward": 0.0, "mean_traj_success": float(i >= first - 1),
                     "success_rate": 0.9 if i >= first - 1 else 0.1} for i in range(20)])
    return {"switch": root / "switch", "fixed": root / "fixed"}


def test_mi_answer_judges_each_k_alone_and_refuses_a_run_twice_or_roots_without_its_tasks(tmp_path, capsys):
    """The same labels and seeds at two K are two studies (one answer each, against the reference
    at that K), not a run twice; a root given twice is refused, and so are roots holding no run
    of a switching task or of a fixed task (once an empty answer with status 0)."""
    from mjx_mips.commands import mi_answer

    small, large = answer_roots(tmp_path / "k8", 9, batch=8), answer_roots(tmp_path / "k16", 12, batch=16)
    out = tmp_path / "answer"
    argv = ["--switch-root", str(small["switch"]), str(large["switch"]), "--fixed-root", str(small["fixed"]), str(large["fixed"])]
    assert mi_answer.main([*argv, "--out", str(out)]) == 0
    text = (out.with_suffix(".md")).read_text()
    assert "**At K = 8.**" in text and "**At K = 16.**" in text and "| 16 | m |" in text and "| 8 | m |" in text
    capsys.readouterr()
    twice = ["--switch-root", str(small["switch"]), str(small["switch"]), "--fixed-root", str(small["fixed"])]
    assert mi_answer.main([*twice, "--out", str(tmp_path / "no")]) == 2
    assert "viapoint_switch100/m/seed0 at K = 8 is in two of the roots" in capsys.readouterr().err
    swapped = ["--switch-root", str(small["fixed"]), "--fixed-root", str(small["switch"])]
    assert mi_answer.main([*swapped, "--out", str(tmp_path / "no")]) == 2
    assert "--switch-root: no finished run of a task with a switch" in capsys.readouterr().err
    assert not list(tmp_path.glob("no*"))


def test_mi_answer_counts_the_tasks_and_switches_it_is_given_and_says_what_separates(tmp_path, capsys):
    """--fixed-tasks and --switches choose what the target counts (the Panda study: one switch, its
    own fixed tasks); --separation tabulates, per fixed task, the labels whose 95% intervals do not
    overlap the reference's ("m" succeeds after 12 iterations in both seeds, reward_em after 5);
    an unknown task or a switch of 0 is one line and status 2."""
    from mjx_mips.commands import mi_answer

    roots, out = answer_roots(tmp_path / "runs", 12), tmp_path / "answer"
    argv = ["--switch-root", str(roots["switch"]), "--fixed-root", str(roots["fixed"])]
    assert mi_answer.main([*argv, "--fixed-tasks", "reach7", "--switches", "100", "--separation", "--out", str(out)]) == 0
    text = out.with_suffix(".md").read_text()
    assert "at S = 100, and on each fixed task" in text and "S = 200" not in text
    assert "viapoint:" not in text and "reach7: samples' success" in text
    row = next(line for line in text.splitlines() if line.startswith("| reach7 (the reference: 5"))
    assert "| m (iterations: 12" in row and row.endswith("| none |")
    for bad, says in (("--fixed-tasks=nosuch", "--fixed-tasks='nosuch': comma-separated task names"),
                      ("--switches=0", "--switches='0': comma-separated positive iterations")):
        capsys.readouterr()
        assert mi_answer.main([*argv, bad, "--out", str(tmp_path / "no")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and says in err[0], err
    assert not list(tmp_path.glob("no*"))


@pytest.mark.slow
def test_mi_answer_killed_at_each_write(tmp_path):
    """mi_answer.py: <out>.md, then <out>.png. Fast twin: test_choose_knob_killed_at_its_write_leaves_the_old_table."""
    roots = {"old": answer_roots(tmp_path / "old_runs", 9), "new": answer_roots(tmp_path / "new_runs", 12)}
    check_kill_at_writes(tmp_path, lambda out, v: [script("mi_answer"), "--switch-root", roots[v]["switch"], "--fixed-root",
                                                   roots[v]["fixed"], "--header", v, "--out", out / "mi_answer"], [1, 2])


@pytest.mark.slow
def test_figure1_killed_at_each_write(tmp_path):
    """figure1.py (one seed: laid out without a seed axis, which once broke it): figure1.png, then
    figure1.md. Old and new differ in the one-shot data set. Fast twin:
    test_choose_knob_killed_at_its_write_leaves_the_old_table."""
    data_seed = {"old": 1, "new": 2}
    check_kill_at_writes(tmp_path, lambda out, v: [script("figure1"), "--K", 8, "--batch", 32, "--iterations", 1, "--seeds", 1,
                                                   "--em-iters", 1, "--data-seed", data_seed[v], "--out", out], [1, 2], timed=True)


@pytest.mark.slow
def test_mi_estimator_killed_at_its_write(tmp_path):
    """mi_estimator.py: mi_estimator.md (old and new differ in --reps). Fast twin:
    test_choose_knob_killed_at_its_write_leaves_the_old_table."""
    reps = {"old": 2, "new": 3}
    check_kill_at_writes(tmp_path, lambda out, v: [script("mi_estimator"), "--reps", reps[v], "--out", out], [1], timed=True)


@pytest.mark.slow
def test_relevance_map_killed_at_its_write(tmp_path):
    """relevance_map.py --run: its PNG, of a run made with kept checkpoints (old and new: two
    seeds). Fast twin: test_choose_knob_killed_at_its_write_leaves_the_old_table."""
    from mjx_mips.experiment import cli

    for seed in (0, 1):
        assert cli.main(["task=synthetic", "method=mi_em_cond", f"seed={seed}", "batch=16", "iterations=3", "checkpoint_every=1",
                         "keep_checkpoints=true", "progress=false", f"out={tmp_path / 'runs'}"]) == 0
    run = {v: tmp_path / "runs" / "synthetic" / "mi_em_cond" / f"seed{s}" for v, s in (("old", 0), ("new", 1))}
    check_kill_at_writes(tmp_path, lambda out, v: [script("relevance_map"), "--run", run[v], "--out", out / "relevance.png"], [1])


@pytest.mark.slow
def test_blend_step_killed_at_its_write(tmp_path):
    """blend_step.py: its report, from two seeds of the committed viapoint_switch mi_em_blend runs
    and their checkpoints at the switch, copied (old and new differ in --header). Fast twin:
    test_choose_knob_killed_at_its_write_leaves_the_old_table."""
    from _committed import copy_committed_run

    runs, ckpts = tmp_path / "runs" / "viapoint_switch" / "mi_em_blend", tmp_path / "ckpts" / "viapoint_switch" / "mi_em_blend"
    ckpts.mkdir(parents=True)
    for seed in (0, 1):
        copy_committed_run("cpu_switch_runs", f"viapoint_switch/mi_em_blend/seed{seed}", runs / f"seed{seed}")
        shutil.copy(ROOT / "results" / "switch_checkpoints" / "viapoint_switch" / "mi_em_blend" / f"seed{seed}.npz", ckpts)
    check_kill_at_writes(tmp_path, lambda out, v: [script("blend_step"), "--root", tmp_path / "runs", "--checkpoints",
                                                   tmp_path / "ckpts", "--header", v, "--out", out / "blend_step.md"], [1])


@pytest.mark.slow
@pytest.mark.parametrize("name", ["bench", "bench_default_run"])
def test_bench_killed_at_its_write_keeps_every_record(tmp_path, name):
    """bench.py and bench_default_run.py add their records (timings: no two runs alike) to
    benchmarks.json in one write. Killed at it: the file keeps the records before, whole; the
    dead temporary held them and the new ones; the command run again adds its own to them and
    leaves no temporary. Fast twin: test_choose_knob_killed_at_its_write_leaves_the_old_table."""
    out = tmp_path / "out"
    argv = {"bench": [script("bench"), "--tasks", "viapoint", "--K", 8, "--cpu-K", 8, "--iter-K", 8, "--repeats", 1,
                      "--skip", "iteration,em", "--out", out],
            "bench_default_run": [script("bench_default_run"), "--out", out, "--run", "task=synthetic", "batch=8", "iterations=2"]}[name]
    r = run(argv, tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    path = out / "benchmarks.json"
    old_bytes = path.read_bytes()
    old = json.loads(old_bytes)
    r = run(argv, tmp_path, kill_at=1)
    assert r.returncode == -signal.SIGKILL, r.stderr[-3000:]
    (dead,) = _temporaries(out)
    assert path.read_bytes() == old_bytes  # the killed write left the file as it was
    held = json.loads((out / dead).read_bytes())  # whole: it parses
    assert held[:len(old)] == old and len(held) > len(old)
    r = run(argv, tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    now = json.loads(path.read_bytes())
    assert now[:len(old)] == old and len(now) - len(old) == len(held) - len(old)
    assert _temporaries(out) == []
    assert {r["task"] for r in now} == {"viapoint" if name == "bench" else "synthetic"}  # the run's task, from its config


def test_bench_default_run_cuts_the_wall_time_at_the_runners_marks_and_sums_the_logs():
    """parts: the wall time from the start to the exit cut at the first mark of each event (a
    multirun's later jobs repeat them), adding up to the whole; None for a run that did not mark
    every event. imports_seconds: the top-level imports of `python -X importtime`, each inner one
    counted inside its parent's cumulative time. compile_seconds: JAX's log per program, tracing
    (to a jaxpr and to MLIR) apart from XLA's compilation."""
    from mjx_mips.commands.bench_default_run import compile_seconds, imports_seconds, parts

    marks = [("cli", 11.0), ("compile", 13.5), ("iterate", 20.0), ("iterated", 30.0), ("written", 30.5), ("cli", 40.0)]
    cut = parts(10.0, marks, 31.0)
    assert cut == {"start": 1.0, "setup": 2.5, "compile": 6.5, "loop": 10.0, "finish": 0.5, "exit": 0.5}
    assert sum(cut.values()) == 31.0 - 10.0
    assert parts(10.0, marks[:3], 31.0) is None
    log = ("import time: self [us] | cumulative | imported package\n"
           "import time:       120 |        120 |   _io\n"      # inside jax: not counted again
           "import time:      2000 |    1500000 | jax\n"
           "import time:        10 |     250000 | mujoco\n"
           "error: something\n")
    assert imports_seconds(log) == 1.75
    log = ("WARNING:jax._src.dispatch:Finished tracing update_one for jit in 0.25 sec\n"
           "Finished jaxpr to MLIR module conversion jit(update_one) in 0.5 sec\n"
           "Finished XLA compilation of jit(update_one) in 3.0 sec\n"
           "Finished XLA compilation of jit(<lambda>) in 1.0 sec\n"
           "Finished XLA compilation of jit(update_one) in 1.0 sec\n")
    assert compile_seconds(log) == {"update_one": {"trace_s": 0.75, "compile_s": 4.0}, "<lambda>": {"trace_s": 0.0, "compile_s": 1.0}}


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


def test_two_processes_adding_benchmark_records_at_once_lose_none(tmp_path):
    """bench.py and bench_default_run.py add their records to one benchmarks.json (read, extend,
    rename): two at once, each adding 30 records one by one from the same instant, keep all 60."""
    path = tmp_path / "benchmarks.json"
    template = benchmark_records(tmp_path / "template.json", 1)  # a record as bench.py writes one
    code = ("import json, os, pathlib, sys, time\n"
            "from mjx_mips.commands.bench_report import add_records\n"
            "path, me = pathlib.Path(sys.argv[1]), sys.argv[2]\n"
            "(record,) = json.loads(pathlib.Path(sys.argv[3]).read_text())\n"
            "(path.parent / f'ready-{me}').touch()\n"
            "while len(list(path.parent.glob('ready-*'))) < 2:\n"
            "    time.sleep(0.001)\n"
            "for i in range(30):\n"
            "    add_records(path, [record | {'writer': me, 'i': i}])\n")
    procs = [subprocess.Popen([sys.executable, "-c", code, str(path), w, str(template)], env=ENV) for w in "ab"]
    assert [p.wait(timeout=300) for p in procs] == [0, 0]
    got = sorted((r["writer"], r["i"]) for r in json.loads(path.read_text()))
    assert got == [(w, i) for w in "ab" for i in range(30)]


def test_bench_removes_only_its_own_lines_of_the_partial_log(tmp_path, capsys, monkeypatch):
    """bench.py logs each record to benchmarks.json.partial (which survives a kill) and, once they
    are in benchmarks.json, takes its own lines out of it: a killed earlier bench's records there
    (which never reached benchmarks.json), its torn last line too, are kept. It used to delete
    the whole log."""
    from mjx_mips.commands import bench

    out = tmp_path / "out"
    out.mkdir()
    left = b'{"task": "viapoint", "impl": "mjx", "killed": true}\n{"task": "via'
    (out / "benchmarks.json.partial").write_bytes(left)
    monkeypatch.setattr(bench, "bench_em", lambda task, K, repeats: {"jax_ms": {"trajectory": 1.0}, "numpy_ms": 2.0, "mu_rel_err": 0.0})
    assert bench.main(["--tasks", "viapoint", "--skip", "cpu,mjx,iteration,fused", "--iter-K", "8", "--out", str(out)]) == 0
    (record,) = json.loads((out / "benchmarks.json").read_text())
    assert record["impl"] == "em_step" and record["iteration_ms"] == 1.0
    assert (out / "benchmarks.json.partial").read_bytes() == left + b"\n"  # a line of its own now
    assert bench.main(["--tasks", "viapoint", "--skip", "cpu,mjx,iteration,fused", "--iter-K", "8", "--out", str(out)]) == 0
    assert (out / "benchmarks.json.partial").read_bytes() == left + b"\n"
    (out / "benchmarks.json.partial").unlink()
    assert bench.main(["--tasks", "viapoint", "--skip", "cpu,mjx,iteration,fused", "--iter-K", "8", "--out", str(out)]) == 0
    assert not (out / "benchmarks.json.partial").exists() and len(json.loads((out / "benchmarks.json").read_text())) == 3


COMMANDS = sorted(p.stem for p in (ROOT / "mjx_mips" / "commands").glob("*.py") if p.stem not in ("__init__", "common"))


def test_every_command_returns_its_status_for_help_never_systemexit(capsys):
    """main(["--help"]) prints the usage and returns 0, as main returns every refusal: argparse's
    exit was a SystemExit out of every command called from Python."""
    import importlib

    assert len(COMMANDS) == 18
    for name in COMMANDS:
        assert importlib.import_module(f"mjx_mips.commands.{name}").main(["--help"]) == 0, name
        captured = capsys.readouterr()
        assert captured.out.startswith("usage: ") and captured.err == "", name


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
    before = _tree(tmp_path)
    monkeypatch.setattr(interrupts, "_received", [signal.SIGINT])
    with pytest.raises(KeyboardInterrupt):
        module.main(argv)
    assert capsys.readouterr().err == "" and _tree(tmp_path) == before, name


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
    assert _entries(tmp_path) == []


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


def test_a_failed_run_of_bench_default_run_is_its_status_and_its_line(tmp_path, capsys):
    """bench_default_run passes on the status and the line of a sweeps/run.py that refused its
    --run override (2, bad input; it was 1, "a bug"), and writes no record."""
    from mjx_mips.commands import bench_default_run

    assert bench_default_run.main(["--out", str(tmp_path / "out"), "--run", "task=nope"]) == 2
    (line,) = stderr_lines(capsys.readouterr().err)
    assert line.startswith("error: python sweeps/run.py task=nope exited with 2: task='nope': choose one of "), line
    assert not (tmp_path / "out" / "benchmarks.json").exists()


def test_bad_benchmark_input_is_one_line_and_status_2(tmp_path, capsys):
    """bench.py's --K and a benchmarks.json that is not a list of records (bench.py,
    bench_default_run.py, bench_report.py; bench_report.py: records that are not objects, lack
    the keys of every record, or those of their impl's table): one line, status 2, before any
    benchmark runs."""
    from mjx_mips.commands import bench, bench_default_run, bench_report

    out = tmp_path / "out"
    out.mkdir()
    (out / "benchmarks.json").write_text('{"not": "a list"}\n')
    records = json.loads(benchmark_records(tmp_path / "two.json", 2).read_text())
    numbers, partial, em_like = tmp_path / "numbers.json", tmp_path / "partial.json", tmp_path / "em_like.json"
    numbers.write_text('[1, 2, "x"]\n')
    partial.write_text(json.dumps([records[0], {k: v for k, v in records[1].items() if k not in ("K", "T")}]))
    em_like.write_text(json.dumps([records[0], records[1] | {"impl": "em_step"}]))  # em_step's table reads em_ms
    cases = [
        (bench, ["--tasks", "viapoint", "--K", "8,x", "--out", str(tmp_path / "other")], "error: argument --K: 'x' is not an integer"),
        (bench, ["--tasks", "viapoint", "--out", str(out)], f"error: {out / 'benchmarks.json'} is not a JSON list of records"),
        (bench_default_run, ["--out", str(out)], f"error: {out / 'benchmarks.json'} is not a JSON list of records"),
        (bench_report, ["--json", str(out / "benchmarks.json"), "--out", str(out)], f"error: {out / 'benchmarks.json'} is not a JSON list of records"),
        (bench_report, ["--json", str(benchmark_records(tmp_path / "b.json", 1)), "--extra", str(tmp_path / "none.md"), "--out", str(out)],
         f"error: --extra {tmp_path / 'none.md'}: No such file or directory"),
        (bench_report, ["--json", str(numbers), "--out", str(out)],
         f"error: {numbers}: record 0 is int, not a record (each record is an object with K, T, command, date, device, impl, task, "
         "versions)"),
        (bench_report, ["--json", str(partial), "--out", str(out)],
         f"error: {partial}: record 1 lacks K, T (each record is an object with K, T, command, date, device, impl, task, versions)"),
        (bench_report, ["--json", str(em_like), "--out", str(out)], f"error: {em_like}: a record lacks 'em_ms', which its impl's table shows"),
    ]
    for module, argv, message in cases:
        assert module.main(argv) == 2, (module.__name__, argv)
        assert stderr_lines(capsys.readouterr().err) == [message], (module.__name__, argv)
    assert sorted(p.name for p in out.iterdir()) == ["benchmarks.json"] and not (tmp_path / "other").exists()


@pytest.mark.slow
def test_replay_killed_at_its_write(tmp_path):
    """replay.py --out: its one report, old or new. Fast twin: test_choose_knob_killed_at_its_write_leaves_the_old_table."""
    from _builders import fabricate_run

    folder = fabricate_run(tmp_path / "runs", "viapoint")
    seed = {"old": 1, "new": 2}
    check_kill_at_writes(tmp_path, lambda out, v: [script("replay"), folder, "--samples", 7, "--seed", seed[v],
                                                   "--out", out / "replay.md"], [1])


@pytest.mark.slow
def test_render_killed_at_each_write(tmp_path):
    """render.py: the GIF, then the filmstrip PNG, each old or new (skipped only where there is
    no GL at all, as tests/test_render.py's real frame is: with a GL library it must render). Fast twin:
    test_choose_knob_killed_at_its_write_leaves_the_old_table."""
    from _builders import fabricate_run

    probe = subprocess.run([sys.executable, "-c", "from mjx_mips import gl; gl.choose()"], env=ENV,
                           capture_output=True, text=True, cwd=tmp_path)
    if probe.returncode != 0:
        skip_only_without_gl(probe.stderr.strip().splitlines()[-1] if probe.stderr.strip() else "no OpenGL backend")
    folder = fabricate_run(tmp_path / "runs", "viapoint")
    size = {"old": ["40", "56"], "new": ["48", "64"]}
    check_kill_at_writes(tmp_path, lambda out, v: [script("render"), folder, "--samples", 2, "--frames", 2, "--every", 25,
                                                   "--size", *size[v], "--out", out], [1, 2])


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
    before = _tree(tmp_path)

    # every run refused (batch=1 is no batch, refused as run.py's batch= is): one line, nothing ran, nothing deleted
    assert mi_study.main(_study(out, "viapoint_switch", "--seeds", "1")[:-4] + ["--batch", "1", "--out", str(out)]) == 2
    assert stderr_lines(capsys.readouterr().err) == ["error: argument --batch: 1 must be >= 2"]
    assert _tree(tmp_path) == before

    # the study's run folder reached through a link into another root: stopped before any run
    assert mi_study.main(_study(out, "viapoint_switch50", "--seeds", "1")) == 5
    assert stderr_lines(capsys.readouterr().err) == [
        f"error: {out / 'viapoint_switch50'} is a symbolic link (to {other / 'viapoint_switch50'}): the study prunes only "
        f"the run folders it made under out={out}, never through a link; nothing deleted"]
    assert _tree(tmp_path) == before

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
    mine = {k: v for k, v in _tree(tmp_path).items() if not k.startswith(("runs/viapoint_switch/reward_em", "runs/multirun.yaml"))}
    assert mine == before

    # a file the study did not write in its own run's checkpoints/: one line, status 5, nothing deleted
    (study / "seed1" / "checkpoints" / "it00010.npz").write_bytes((out / "viapoint_switch" / "mine" / "seed0" / "checkpoints"
                                                                  / "it00010.npz").read_bytes())  # another run's
    (study / "seed0" / "checkpoints" / "notes.txt").write_text("mine too\n")
    capsys.readouterr()
    now = _tree(tmp_path)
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
    assert _tree(tmp_path) == now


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
