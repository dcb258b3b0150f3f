"""Every output of the study commands and of tabulate.py, switch_timing.py, export.py, replay.py
and render.py is renamed into place whole: a SIGKILL at any write (tests/_kill_at_write.py, at
the worst instant: the temporary written, not yet renamed) leaves each output file with its old
bytes or its complete new ones, and the same command run again writes the new outputs and
removes the dead temporary; bench.py's records are never lost.
"""
from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys

import pytest

from _builders import benchmark_records, switch_root, tabulate_root, tuning_root
from _cli import ENV, ROOT, check_kill_at_writes, run_script, script, skip_only_without_gl, temporaries_in


# --------------------------------------------------------------------------- a kill at each write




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
    r = run_script([script("choose_knob"), *argv("new")], tmp_path, kill_at=1)
    assert r.returncode == -signal.SIGKILL, r.stderr[-3000:]
    (dead,) = temporaries_in(out)
    assert dead.startswith(".tuning.md.tmp") and (out / "tuning.md").read_bytes() == old
    assert choose_knob.main([str(x) for x in argv("new")]) == 0
    new = (out / "tuning.md").read_bytes()
    assert new != old and new.replace(b"\n\nnew\n\n", b"\n\nold\n\n") == old
    assert (out / dead).exists() is False and temporaries_in(out) == []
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
    assert run_script(argv("old"), tmp_path).returncode == 0
    assert run_script(argv("new"), tmp_path, kill_at=2).returncode == -signal.SIGKILL
    digest = lambda: hashlib.sha256((out / "motion.csv").read_bytes()).hexdigest()  # noqa: E731
    assert json.loads((out / "motion.json").read_text())["csv_sha256"] != digest()
    assert run_script(argv("new"), tmp_path).returncode == 0
    assert json.loads((out / "motion.json").read_text())["csv_sha256"] == digest()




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
    r = run_script(argv, tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    path = out / "benchmarks.json"
    old_bytes = path.read_bytes()
    old = json.loads(old_bytes)
    r = run_script(argv, tmp_path, kill_at=1)
    assert r.returncode == -signal.SIGKILL, r.stderr[-3000:]
    (dead,) = temporaries_in(out)
    assert path.read_bytes() == old_bytes  # the killed write left the file as it was
    held = json.loads((out / dead).read_bytes())  # whole: it parses
    assert held[:len(old)] == old and len(held) > len(old)
    r = run_script(argv, tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    now = json.loads(path.read_bytes())
    assert now[:len(old)] == old and len(now) - len(old) == len(held) - len(old)
    assert temporaries_in(out) == []
    assert {r["task"] for r in now} == {"viapoint" if name == "bench" else "synthetic"}  # the run's task, from its config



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
