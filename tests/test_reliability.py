"""Reliability: diverging rollouts are masked, killed runs resume to identical metrics, finished
runs are skipped, results are never overwritten by accident, and the same seed gives the same
numbers."""
import pathlib
import dataclasses
import os
import signal
import time

import jax
import numpy as np
import pytest

from _cli import metrics, run_cli, start_cli
from mjx_mips.experiment.config import default_config, experiment_from_config
from mjx_mips.experiment.runner import RunError, execute
from mjx_mips.methods import make_method
from mjx_mips.mi import MISettings
from mjx_mips.promp import sample_weights
from mjx_mips.rollout import make_rollout
from mjx_mips.search import make_search
from tasks import get_task

SYNTH = ["task=synthetic", "batch=64", "progress=false"]


def _exp(task_names=("synthetic", "viapoint"), method="mi_em", **run):
    return experiment_from_config(default_config() | run, method, task_names)


def test_diverged_samples_are_counted_and_kept_out_of_every_update():
    task = dataclasses.replace(get_task("viapoint"), horizon=20)
    search = make_search(task, make_method("mi_em", 16, task.n_weights), MISettings(n_bins=4))
    state = search.init()
    W = sample_weights(state.promp, jax.random.PRNGKey(0), 16)
    bad = W.at[:3].set(1e8)  # servo forces overflow: these three states turn NaN
    ro = make_rollout(task)(bad)
    assert not np.any(np.asarray(ro.finite)[:3]) and np.all(np.asarray(ro.finite)[3:])
    new, m = jax.jit(search.update_phase)(state, bad, ro)
    assert int(m["n_diverged"]) == 3
    assert all(np.all(np.isfinite(np.asarray(v))) for v in m.values()), m
    assert all(np.all(np.isfinite(np.asarray(x))) for x in jax.tree.leaves(new))
    # the update equals one made from the 13 good samples alone
    good = jax.tree.map(lambda x: x[3:], ro)
    search13 = make_search(task, make_method("mi_em", 13, task.n_weights), MISettings(n_bins=4))
    ref, _ = jax.jit(search13.update_phase)(state, bad[3:], good)
    np.testing.assert_allclose(np.asarray(new.promp.mu_w), np.asarray(ref.promp.mu_w), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(np.asarray(new.promp.Sigma_w), np.asarray(ref.promp.Sigma_w), rtol=1e-4, atol=1e-6)  # float32 sums in another order


def test_a_batch_that_diverges_entirely_stops_the_run(tmp_path):
    task = dataclasses.replace(get_task("viapoint"), horizon=10, init_std=1e9)
    exp = _exp(task="viapoint", batch=8, iterations=3, out=str(tmp_path), progress=False)
    method = make_method("mi_em", 8, task.n_weights)
    with pytest.raises(RunError, match="all 8 rollouts diverged"):
        execute(exp, lambda n: make_search(task, method, exp.mi, n_seeds=n))
    folder = tmp_path / "viapoint" / "mi_em" / "seed0"
    assert not (folder / "summary.json").exists()
    assert (folder / "metrics.jsonl").read_text() == ""  # no NaN row was logged


def test_kill_and_resume_gives_the_uninterrupted_metrics(tmp_path):
    args = SYNTH + ["iterations=1500", "checkpoint_every=40"]
    ref = run_cli(*args, f"out={tmp_path / 'ref'}")
    assert ref.returncode == 0, ref.stderr[-2000:]
    folder = tmp_path / "run" / "synthetic" / "mi_em" / "seed0"
    proc = start_cli(*args, f"out={tmp_path / 'run'}")
    deadline = time.time() + 300
    while time.time() < deadline:  # kill it mid-run, after a few checkpoints
        log = folder / "metrics.jsonl"
        if log.exists() and log.read_text().count("\n") >= 200:
            break
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (folder / "summary.json").exists(), "the run finished before it could be killed"
    resumed = run_cli(*args, f"out={tmp_path / 'run'}")
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert "resuming at iteration" in resumed.stderr
    assert metrics(folder) == metrics(tmp_path / "ref" / "synthetic" / "mi_em" / "seed0")  # bitwise


def test_same_seed_same_metrics_and_finished_runs_are_skipped(tmp_path):
    a = run_cli("-m", *SYNTH, "iterations=5", "seed=0,1", f"out={tmp_path / 'a'}")
    b = run_cli(*SYNTH, "iterations=5", "seed=1", f"out={tmp_path / 'b'}")
    assert a.returncode == 0 and b.returncode == 0, a.stderr + b.stderr
    run1 = tmp_path / "a" / "synthetic" / "mi_em" / "seed1"
    assert metrics(run1) == metrics(tmp_path / "b" / "synthetic" / "mi_em" / "seed1")
    assert metrics(run1) != metrics(tmp_path / "a" / "synthetic" / "mi_em" / "seed0")
    stamp = (run1 / "metrics.jsonl").stat().st_mtime_ns
    again = run_cli("-m", *SYNTH, "iterations=5", "seed=0,1", f"out={tmp_path / 'a'}")
    assert again.returncode == 0 and again.stderr.count("finished already") == 2
    assert (run1 / "metrics.jsonl").stat().st_mtime_ns == stamp
    redo = run_cli(*SYNTH, "iterations=5", "seed=1", "overwrite=true", f"out={tmp_path / 'a'}")
    assert redo.returncode == 0 and (run1 / "metrics.jsonl").stat().st_mtime_ns != stamp
    assert metrics(run1) == metrics(tmp_path / "b" / "synthetic" / "mi_em" / "seed1")


def test_another_configuration_never_overwrites_results(tmp_path):
    first = run_cli(*SYNTH, "iterations=3", f"out={tmp_path}")
    assert first.returncode == 0
    folder = tmp_path / "synthetic" / "mi_em" / "seed0"
    before = (folder / "metrics.jsonl").read_bytes()
    other = run_cli(*SYNTH, "iterations=3", "method.epsilon=1.5", f"out={tmp_path}")
    assert other.returncode == 2
    assert "holds a run with another configuration (method.epsilon=0.5->1.5)" in other.stderr
    assert (folder / "metrics.jsonl").read_bytes() == before


def test_an_invalid_mjcf_file_is_a_one_line_error(tmp_path, monkeypatch):
    import tasks
    from mjx_mips.experiment.cli import run_experiment
    from mjx_mips.validation import ConfigError

    bad = tmp_path / "broken.xml"
    bad.write_text("<mujoco><worldbody><body></mujoco>")
    tasks.task_names()  # discover the real tasks first; the two below leave with the test
    for name, xml in (("broken_xml", bad), ("missing_xml", tmp_path / "none.xml")):
        monkeypatch.setitem(tasks._REGISTRY, name, dataclasses.replace(get_task("viapoint"), name=name, xml=str(xml)))
    for name in ("broken_xml", "missing_xml"):
        with pytest.raises(ConfigError) as e:
            exp = _exp(tasks.task_names(), task=name, batch=8, iterations=1, out=str(tmp_path / "out"))
            run_experiment(exp, tasks.get_task)
        assert "\n" not in str(e.value) and ("xml" in str(e.value).lower())
    assert not (tmp_path / "out").exists()
