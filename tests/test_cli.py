"""`python sweeps/run.py` as a user runs it: every method on a tiny batch, and bad input; in a
process of its own (the full tier) and in this one (cli.main as sweeps/run.py calls it: the fast
tier)."""
import json
import math

import pytest

from _cli import metrics, run_cli
from _fake_search import cli_run
from mjx_mips.experiment.cli import validate_all
from mjx_mips.methods import make_method, method_names
from mjx_mips.validation import ConfigError

METHODS = ("mi_em", "reward_em", "pi2", "cmaes")
TASKS = ("synthetic", "viapoint")


@pytest.mark.slow
def test_every_method_runs_the_default_task(tmp_path):
    """One multirun (one process, one compile of the rollout) of all methods, K = 32, 3 iterations."""
    r = run_cli("-m", "task=viapoint", f"method={','.join(METHODS)}", "batch=32", "iterations=3", f"out={tmp_path}")
    assert r.returncode == 0, r.stderr[-2000:]
    for method in METHODS:
        folder = tmp_path / "viapoint" / method / "seed0"
        rows = metrics(folder)
        assert [row["iteration"] for row in rows] == [0, 1, 2]
        assert all(math.isfinite(v) for row in rows for v in row.values())
        assert rows[-1]["rollouts"] == 96
        summary = json.loads((folder / "summary.json").read_text())
        assert summary["method"] == method and summary["batch"] == 32
        assert (folder / "config.yaml").exists() and (folder / "checkpoint.npz").exists()


BAD_INPUT = [
        (["task=nope"], "error: task='nope': choose one of "),
        (["method=ppo"], "error: method='ppo': choose one of mi_em, reward_em, pi2, cmaes"),
        (["batch=0"], "error: batch=0: must be an integer >= 2"),
        (["iterations=-3"], "error: iterations=-3: must be an integer >= 1"),
        (["method.epsilon=0"], "error: method.epsilon=0: must be > 0"),
        (["method=pi2", "method.epsilon=1"], "error: method.epsilon='1': unknown key for method pi2: its keys are min_std, h"),
        (["batch=32", "mi.n_bins=1"], "error: mi.n_bins=1: must be an integer >= 2"),
        (["batch=32", "mi.n_bins=17"], "error: mi.n_bins=17: must be between 2 and batch/2 = 16"),
        (["batch=["], "error: override='batch=[': malformed"),
        (["colour=red"], "error: colour='red': unknown key: allowed keys are task, seed"),
        (["-m", "seed=0,-1"], "error: seed=-1: must be an integer >= 0"),
        (["seed=1", "seed=2"], "error: seed='2': seed is given twice"),
        (["~task"], "error: ~task='null': settings can be set, not added (+) or deleted (~)"),
]


@pytest.mark.slow
@pytest.mark.parametrize("args, message", BAD_INPUT)
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, args, message):
    r = run_cli(*args, f"out={tmp_path / 'out'}", timeout=120)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(message), r.stderr
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("args, message", BAD_INPUT)
def test_bad_input_in_this_process_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys, fake, args, message):
    status, lines = cli_run(capsys, *args, f"out={tmp_path / 'out'}")
    assert status == 2 and len(lines) == 1 and lines[0].startswith(message), lines
    assert fake == [] and not (tmp_path / "out").exists()  # nothing was built, nothing written


def test_every_method_runs_for_real_in_this_process(tmp_path, capsys):
    """Every registered method, the real search, as the runner runs it: synthetic at K = 64 with
    6 bins, the shapes test_methods.py compiles too (the session's cache serves both)."""
    status, lines = cli_run(capsys, "-m", "task=synthetic", f"method={','.join(method_names())}", "batch=64", "mi.n_bins=6",
                            "iterations=2", "progress=false", f"out={tmp_path}")
    assert status == 0, lines
    for method in method_names():
        folder = tmp_path / "synthetic" / make_method(method, 64, 20).label / "seed0"  # the label: name + variant
        rows = metrics(folder)
        assert [row["iteration"] for row in rows] == [0, 1] and rows[-1]["rollouts"] == 128
        assert all(math.isfinite(v) for row in rows for v in row.values())
        assert json.loads((folder / "summary.json").read_text())["method"] == method


def test_a_run_marks_its_phases_on_the_timeline_it_is_given(tmp_path, capsys, monkeypatch):
    """With $MJX_MIPS_TIMELINE set, a run marks the command line's entry, the compile, the loop,
    its end and the summaries written, once each and in that order, on the one monotonic clock
    (bench_default_run cuts the wall time there); without it, nothing is written anywhere."""
    from mjx_mips.experiment import timeline

    marks = tmp_path / "marks.txt"
    monkeypatch.setenv(timeline.ENV, str(marks))
    before = timeline.now()
    status, lines = cli_run(capsys, "task=synthetic", "batch=8", "iterations=2", "progress=false", f"out={tmp_path / 'a'}")
    assert status == 0, lines
    events = timeline.read(marks)
    assert [e for e, _ in events] == list(timeline.EVENTS)
    times = [t for _, t in events]
    assert before <= times[0] and times == sorted(times) and times[-1] <= timeline.now()
    monkeypatch.delenv(timeline.ENV)
    marks.unlink()
    status, lines = cli_run(capsys, "task=synthetic", "batch=8", "iterations=2", "progress=false", f"out={tmp_path / 'b'}")
    assert status == 0 and not marks.exists() and timeline.read(marks) == []


@pytest.mark.slow
def test_debug_flag_shows_the_traceback(tmp_path):
    r = run_cli("batch=0", "debug=true", f"out={tmp_path}", timeout=120)
    assert r.returncode != 0 and "Traceback" in r.stderr and "batch=0" in r.stderr


def test_a_multirun_is_validated_whole_before_any_job_runs(tmp_path):
    out = f"out={tmp_path}"  # never the default runs/ of the working directory, which may hold a user's runs
    with pytest.raises(ConfigError, match="epsilon=-1"):
        validate_all(["-m", "task=synthetic", "method.epsilon=0.5,-1", out])
    jobs = validate_all(["-m", "task=synthetic,viapoint", "method=mi_em,pi2", "seed=0,1", "batch=64", out])
    assert len(jobs) == 8 and {(j.run.task, j.method, j.run.seed) for j in jobs} == {
        (t, m, s) for t in ("synthetic", "viapoint") for m in ("mi_em", "pi2") for s in (0, 1)
    }


@pytest.mark.slow
def test_a_multirun_runs_through_hydras_joblib_launcher(tmp_path):
    """Validation up front, the jobs launched by the plugin in its own worker processes."""
    r = run_cli("-m", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2", "task=synthetic", "seed=0,1",
                "batch=32", "iterations=3", "progress=false", f"out={tmp_path}")
    assert r.returncode == 0, r.stderr[-2000:]
    for seed in (0, 1):
        folder = tmp_path / "synthetic" / "mi_em" / f"seed{seed}"
        assert [row["iteration"] for row in metrics(folder)] == [0, 1, 2] and (folder / "summary.json").exists()
    bad = run_cli("-m", "hydra/launcher=joblib", "task=synthetic", "seed=0,-1", f"out={tmp_path / 'bad'}")
    assert bad.returncode == 2 and bad.stderr.startswith("error: seed=-1") and not (tmp_path / "bad").exists()


@pytest.mark.slow
def test_a_task_whose_targets_change_runs_through_the_switch(tmp_path):
    """viapoint_switch adds a target at iteration 20: the runs' shapes change mid-search."""
    r = run_cli("task=viapoint_switch", "batch=16", "iterations=21", "progress=false", f"out={tmp_path}")
    assert r.returncode == 0, r.stderr[-2000:]
    rows = metrics(tmp_path / "viapoint_switch" / "mi_em" / "seed0")
    assert [row["iteration"] for row in rows] == list(range(21))
