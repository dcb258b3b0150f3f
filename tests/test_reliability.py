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
from mjx_mips.tasks import get_task

SYNTH = ["task=synthetic", "batch=64", "progress=false"]


def _exp(method="mi_em", **run):
    return experiment_from_config(default_config() | run, method)


def test_diverged_samples_are_counted_and_kept_out_of_every_update():
    task = dataclasses.replace(get_task("viapoint"), horizon=20)
    search = make_search(task, make_method("mi_em", 16, task.n_weights), MISettings(n_bins=4))
    state = search.init()
    W = sample_weights(state.promp, jax.random.PRNGKey(0), 16)
    bad = W.at[:3].set(1e8)  # servo forces overflow: these three states turn NaN
    ro = make_rollout(task)(bad)
    assert not np.any(np.asarray(ro.finite)[:3]) and np.all(np.asarray(ro.finite)[3:])
    new, m = search.update_phase(state, bad, ro)
    assert int(m["n_diverged"]) == 3
    assert all(np.all(np.isfinite(np.asarray(v))) for v in m.values()), m
    assert all(np.all(np.isfinite(np.asarray(x))) for x in jax.tree.leaves(new))
    # the update equals one made from the 13 good samples alone
    good = jax.tree.map(lambda x: x[3:], ro)
    search13 = make_search(task, make_method("mi_em", 13, task.n_weights), MISettings(n_bins=4))
    ref, _ = search13.update_phase(state, bad[3:], good)
    np.testing.assert_allclose(np.asarray(new.promp.mu_w), np.asarray(ref.promp.mu_w), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(np.asarray(new.promp.Sigma_w), np.asarray(ref.promp.Sigma_w), rtol=1e-4, atol=1e-6)  # float32 sums in another order


def test_a_batch_that_diverges_entirely_stops_the_run(tmp_path):
    task = dataclasses.replace(get_task("viapoint"), horizon=10, init_std=1e9)
    exp = _exp(task="viapoint", batch=8, iterations=3, out=str(tmp_path), progress=False)
    method = make_method("mi_em", 8, task.n_weights)
    with pytest.raises(RunError, match="all 8 rollouts diverged"):
        execute(exp, lambda n: make_search(task, method, exp.mi, n_seeds=n))
    folder = tmp_path / "viapoint" / "mi_em" / "seed0"
    # it failed before its first checkpoint: nothing half-written is left, no NaN row was logged
    assert not folder.exists() and not (tmp_path / "viapoint" / "mi_em" / "seed0.partial").exists()


@pytest.mark.slow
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


@pytest.mark.slow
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


@pytest.mark.slow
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
    from mjx_mips import tasks
    from mjx_mips.experiment.cli import run_experiment
    from mjx_mips.validation import ConfigError

    bad = tmp_path / "broken.xml"
    bad.write_text("<mujoco><worldbody><body></mujoco>")
    for name, xml in (("broken_xml", bad), ("missing_xml", tmp_path / "none.xml")):
        monkeypatch.setitem(tasks._REGISTRY, name, dataclasses.replace(get_task("viapoint"), name=name, xml=str(xml)))
    for name in ("broken_xml", "missing_xml"):
        with pytest.raises(ConfigError) as e:
            exp = _exp(task=name, batch=8, iterations=1, out=str(tmp_path / "out"))
            run_experiment(exp)
        assert "\n" not in str(e.value) and ("xml" in str(e.value).lower())
    assert not (tmp_path / "out").exists()


# --------------------------------------------------------------------------- second pass (issue: no lost runs)
# Each of these failed before the run folder got a lock, checked metrics and a staging folder.

def _wait_for(path: pathlib.Path, lines: int = 0, timeout: float = 300) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline:
        if path.exists() and (lines == 0 or path.read_text().count("\n") >= lines):
            return
        time.sleep(0.05)
    raise AssertionError(f"{path} did not appear in {timeout} s")


def _one_line(r, status: int, needle: str) -> None:
    lines = r.stderr.strip().splitlines()
    assert r.returncode == status, r.stderr[-2000:]
    assert len(lines) == 1 and needle in lines[0], r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.slow
def test_a_second_process_on_a_live_run_is_refused_naming_the_holder(tmp_path):
    args = SYNTH + ["iterations=3000", "checkpoint_every=50", f"out={tmp_path}"]
    first = start_cli(*args)
    try:
        owner = tmp_path / "synthetic" / "mi_em" / "seed0.owner"
        _wait_for(owner)
        second = run_cli(*args)
        _one_line(second, 4, f"is being written by pid {first.pid} on ")
        assert first.poll() is None  # the live run goes on, untouched
    finally:
        first.kill()
        first.wait()


@pytest.mark.slow
def test_resume_refuses_metrics_that_do_not_cover_the_checkpoint_and_deletes_nothing(tmp_path):
    ok = run_cli(*SYNTH, "iterations=30", "checkpoint_every=10", f"out={tmp_path}")
    assert ok.returncode == 0
    folder = tmp_path / "synthetic" / "mi_em" / "seed0"
    (folder / "summary.json").unlink()  # as if killed after the last checkpoint
    log = folder / "metrics.jsonl"
    rows = log.read_text().splitlines()
    for damage in ("\n".join(rows[:10] + [""] + rows[11:]) + "\n",   # a blank line in the middle
                   "\n".join(rows[:10] + ["{torn"] + rows[11:]) + "\n",  # a torn line in the middle
                   "\n".join(rows[:12]) + "\n",                      # rows 0-11 only, checkpoint at 30
                   ""):                                              # deleted
        log.write_text(damage)
        r = run_cli(*SYNTH, "iterations=30", "checkpoint_every=10", f"out={tmp_path}")
        _one_line(r, 5, "overwrite=true starts this run again")
        assert log.read_text() == damage and (folder / "checkpoint.npz").exists()  # nothing deleted
    log.write_text("\n".join(rows) + "\n" + rows[-1][:20])  # only the last line torn: that one is redone
    r = run_cli(*SYNTH, "iterations=30", "checkpoint_every=10", f"out={tmp_path}")
    assert r.returncode == 0 and [x["iteration"] for x in metrics(folder)] == list(range(30))


@pytest.mark.slow
def test_a_checkpoint_of_another_configuration_is_refused(tmp_path):
    for eps, out in (("0.5", "a"), ("2.0", "b")):
        r = run_cli(*SYNTH, "iterations=10", "checkpoint_every=5", f"method.epsilon={eps}", f"out={tmp_path / out}")
        assert r.returncode == 0
    a = tmp_path / "a" / "synthetic" / "mi_em" / "seed0"
    (a / "summary.json").unlink()
    (a / "checkpoint.npz").write_bytes((tmp_path / "b" / "synthetic" / "mi_em" / "seed0" / "checkpoint.npz").read_bytes())
    r = run_cli(*SYNTH, "iterations=10", "checkpoint_every=5", f"out={tmp_path / 'a'}")
    _one_line(r, 5, "was written by another configuration (method.epsilon=2.0->0.5;")


@pytest.mark.slow
@pytest.mark.parametrize("name, damage", [("checkpoint.npz", b"PK\x03\x04 not a zip"), ("config.yaml", b"task: [unclosed"),
                                          ("summary.json", b'{"task": ')])
def test_a_damaged_file_is_one_line_and_kept(tmp_path, name, damage):
    assert run_cli(*SYNTH, "iterations=5", f"out={tmp_path}").returncode == 0
    folder = tmp_path / "synthetic" / "mi_em" / "seed0"
    if name == "checkpoint.npz":
        (folder / "summary.json").unlink()  # so that the rerun tries to resume from it
    (folder / name).write_bytes(damage)
    r = run_cli(*SYNTH, "iterations=5", f"out={tmp_path}")
    _one_line(r, 5, f"{name} is damaged")
    assert (folder / name).read_bytes() == damage


@pytest.mark.slow
def test_a_failed_first_attempt_neither_blocks_the_retry_nor_costs_a_finished_run(tmp_path):
    # a run killed before its first checkpoint (as an out-of-memory crash would be) leaves nothing behind
    args = SYNTH + ["iterations=3000", "checkpoint_every=2000", f"out={tmp_path}"]
    proc = start_cli(*args)
    partial = tmp_path / "synthetic" / "mi_em" / "seed0.partial"
    _wait_for(partial / "metrics.jsonl", lines=20)
    proc.kill()
    proc.wait()
    retry = run_cli("task=synthetic", "progress=false", "batch=32", "iterations=4", f"out={tmp_path}")  # another configuration: allowed
    assert retry.returncode == 0, retry.stderr
    folder = tmp_path / "synthetic" / "mi_em" / "seed0"
    done = metrics(folder)
    # overwrite=true that dies before its first checkpoint: the finished run is still there
    proc = start_cli(*SYNTH, "iterations=3000", "checkpoint_every=2000", "overwrite=true", f"out={tmp_path}")
    _wait_for(partial / "metrics.jsonl", lines=20)
    proc.kill()
    proc.wait()
    assert metrics(folder) == done and (folder / "summary.json").exists()


@pytest.mark.slow
def test_a_folder_conflict_is_found_before_a_multirun_starts(tmp_path):
    other = run_cli(*SYNTH, "iterations=3", "seed=1", "method.epsilon=1.5", f"out={tmp_path}")
    assert other.returncode == 0
    r = run_cli("-m", *SYNTH, "iterations=3", "seed=0,1,2", f"out={tmp_path}")
    _one_line(r, 2, "seed1 holds a run with another configuration (method.epsilon=1.5->0.5)")
    assert not (tmp_path / "synthetic" / "mi_em" / "seed0").exists()  # nothing ran
    r = run_cli("-m", "task=synthetic", "batch=64", "method=cmaes", "method.std_init=0.5,1.0", f"out={tmp_path / 'c'}")
    _one_line(r, 2, "two jobs of this command write")


@pytest.mark.slow
@pytest.mark.parametrize("args, status, needle", [
    (["out=${oc.env:MJX_MIPS_NO_SUCH_VARIABLE}"], 2, "MJX_MIPS_NO_SUCH_VARIABLE"),
    (["batch=16777216"], 2, "batch=16777216: must be an integer >= 2 and < 16777216"),
])
def test_more_bad_input_is_one_line(tmp_path, args, status, needle):
    out = [] if any(a.startswith("out=") for a in args) else [f"out={tmp_path / 'out'}"]
    _one_line(run_cli("task=synthetic", *args, *out, timeout=120), status, needle)
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_an_out_that_is_a_file_is_one_line(tmp_path):
    f = tmp_path / "results"
    f.write_text("not a folder")
    _one_line(run_cli(*SYNTH, f"out={f}", timeout=120), 2, "is a file, not a folder")


@pytest.mark.slow
def test_ctrl_c_says_how_to_resume_and_the_rerun_resumes(tmp_path):
    args = SYNTH + ["iterations=600", "checkpoint_every=20", f"out={tmp_path}"]
    proc = start_cli(*args)
    folder = tmp_path / "synthetic" / "mi_em" / "seed0"
    _wait_for(folder / "checkpoint.npz")
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert err.decode().strip().splitlines()[-1] == "interrupted; rerun the same command to resume"
    assert "Traceback" not in err.decode()
    assert not (folder / "summary.json").exists(), "the run finished before it could be interrupted"
    resumed = run_cli(*args)
    assert resumed.returncode == 0 and "resuming at iteration" in resumed.stderr
    assert [r["iteration"] for r in metrics(folder)] == list(range(600))


def test_write_failures_are_one_line_and_leave_no_temp_file(tmp_path, monkeypatch):
    from mjx_mips.experiment import store
    from mjx_mips.experiment.cli import failure

    target = tmp_path / "f.json"

    def full_disk(src, dst):
        raise OSError(28, "No space left on device", str(dst))

    monkeypatch.setattr(store.os, "replace", full_disk)
    with pytest.raises(OSError) as e:
        store.atomic_write(target, b"{}")
    assert list(tmp_path.iterdir()) == []  # neither the file nor its temp
    status, message = failure(e.value, _exp(task="synthetic"))
    assert status == 6 and message.startswith("[synthetic/mi_em/seed0] cannot write") and "No space left on device" in message


def test_a_temporary_file_left_by_a_killed_write_is_removed_by_the_next(tmp_path):
    """A process killed between atomic_write's temporary file and its rename leaves
    .<name>.tmp<pid>; the next write of the same file removes it if that pid is gone, and leaves
    a live writer's alone."""
    import subprocess
    import sys

    from mjx_mips.experiment import store

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    dead_pid = int(dead.stdout)  # exited: no process has this pid now (unless reused, vanishingly unlikely)
    target = tmp_path / "table.md"
    stale, live = tmp_path / f".table.md.tmp{dead_pid}", tmp_path / f".table.md.tmp{os.getppid()}"
    stale.write_bytes(b"half")
    live.write_bytes(b"being written")
    store.atomic_write(target, b"whole")
    assert target.read_bytes() == b"whole" and not stale.exists() and live.exists()


def test_device_out_of_memory_and_unexpected_errors_are_one_line():
    from mjx_mips.experiment.cli import failure

    exp = _exp(task="synthetic", batch=4096)
    oom = RuntimeError("RESOURCE_EXHAUSTED: Out of memory while trying to allocate 81604378624 bytes.\nBufferAssignment ...")
    status, message = failure(oom, exp)
    assert status == 6 and message == ("[synthetic/mi_em/seed0] out of device memory at batch=4096: set chunk= (e.g. "
                                       "chunk=1024) to simulate fewer worlds at a time, or a smaller batch=")
    status, message = failure(TypeError("bad operand\nmore"), exp)
    assert status == 1 and message == "[synthetic/mi_em/seed0] unexpected TypeError: bad operand (debug=true shows the traceback)"
