"""Sweeps through Hydra's Submitit launcher (issue 39, deliverable 4): `hydra/launcher=submitit_local`
runs each job of a multirun as a Submitit job (a controller process and its task, as on a
cluster's node), with the joblib launcher's guarantees: every job checked before any starts,
the seeds of one configuration one program, each job's status and one line back in the launching
process, the run locks, a launcher's death or signal stopping its jobs, and the rerun resuming
them to the uninterrupted metrics. `submitit_slurm` is the same code on a SLURM cluster
(docs/cluster.md), not run here. Real processes: the full tier; what is checked in this process:
the fast one."""
import json
import os
import signal
import time

import numpy as np
import pytest

from _cli import alive, lock_held, metrics, owner_pids, run_cli, start_cli, stderr_lines, wait_until_gone
from _fake_search import patch
from mjx_mips.experiment import cli
from mjx_mips.experiment.store import checkpoint_bytes

SUBMITIT = ["-m", "hydra/launcher=submitit_local", "hydra.launcher.timeout_min=30"]
SMALL = ["task=synthetic", "batch=8", "iterations=3", "progress=false"]
LONG = 1500  # iterations: ~20 s of a job on 2 busy cores, past the signal, short enough to finish on the rerun




@pytest.mark.slow
def test_a_multirun_runs_through_submitits_local_launcher(tmp_path):
    """Two configurations, two seeds each as one program per job: four run folders, each summary
    saying its seeds ran together, a line per job naming its log, Hydra's record in out=, the
    jobs' statuses folder gone. Bad input is one line before any job is submitted."""
    r = run_cli(*SUBMITIT, *SMALL, "method=mi_em,pi2", "seed=0", "n_seeds=2", f"out={tmp_path}")
    assert r.returncode == 0, r.stderr[-3000:]
    for method in ("mi_em", "pi2"):
        for seed in (0, 1):
            folder = tmp_path / "synthetic" / method / f"seed{seed}"
            assert [row["iteration"] for row in metrics(folder)] == [0, 1, 2]
            assert json.loads((folder / "summary.json").read_text())["n_seeds_together"] == 2
    lines = stderr_lines(r.stderr)
    assert [line.split(" (its log: ")[0] for line in lines] == ["[synthetic/mi_em/seed0..1] done", "[synthetic/pi2/seed0..1] done"]
    assert all(os.path.isfile(line.split(" (its log: ")[1].rstrip(")")) for line in lines)
    assert (tmp_path / "multirun.yaml").is_file()
    assert sorted(p.name for p in (tmp_path / ".submitit").iterdir() if not p.name[0].isdigit()) == []  # job folders alone
    bad = run_cli(*SUBMITIT, *SMALL, "seed=0,-1", f"out={tmp_path / 'bad'}")
    assert bad.returncode == 2 and stderr_lines(bad.stderr) == [bad.stderr.strip()] and bad.stderr.startswith("error: seed=-1")
    assert not (tmp_path / "bad").exists()


@pytest.mark.slow
def test_a_submitit_job_reports_its_status_and_its_line(tmp_path, capsys, monkeypatch):
    """Damage only the job finds (a checkpoint, digest and all, of another state's arrays): its 5
    and its one line (naming its log) come back from the job, the other job finishes, the folder
    is left as it was."""
    args = ["task=synthetic", "batch=8", "iterations=2", "checkpoint_every=1", "progress=false", f"out={tmp_path}"]
    patch(monkeypatch, interrupt_at=1)
    assert cli.main([*args, "seed=1"]) == 130  # seed1: a checkpoint at iteration 1
    capsys.readouterr()
    folder = tmp_path / "synthetic" / "mi_em" / "seed1"
    with np.load(folder / "checkpoint.npz") as z:
        identity, run_id, rows = json.loads(str(z["config"])), str(z["run_id"]), str(z["rows_digest"])
    (folder / "checkpoint.npz").write_bytes(checkpoint_bytes({"other": np.zeros(3)}, 1, identity, run_id, rows))
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    r = run_cli(*SUBMITIT, *args, "seed=0,1")
    assert r.returncode == 5, r.stderr[-3000:]
    (line,) = [x for x in stderr_lines(r.stderr) if x.startswith("error:")]
    assert line.startswith("error: [synthetic/mi_em/seed1] ") and "holds other arrays than this configuration's state" in line
    assert " (its log: " in line
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before
    assert (tmp_path / "synthetic" / "mi_em" / "seed0" / "summary.json").exists()


@pytest.mark.slow
def test_a_run_another_process_writes_is_one_line_and_status_4_before_any_job(tmp_path):
    """Its lock held (here, by this process): the multirun is refused as a whole before anything
    is submitted, as with every launcher."""
    from filelock import FileLock

    (tmp_path / "synthetic" / "mi_em").mkdir(parents=True)
    with FileLock(str(tmp_path / "synthetic" / "mi_em" / "seed1.lock")):
        r = run_cli(*SUBMITIT, *SMALL, "seed=0,1", f"out={tmp_path}")
    assert r.returncode == 4, r.stderr[-3000:]
    (line,) = stderr_lines(r.stderr)
    assert line.startswith("error: ") and "is being written by" in line
    assert not (tmp_path / ".submitit").exists() and not (tmp_path / "synthetic" / "mi_em" / "seed0").exists()


@pytest.mark.slow
@pytest.mark.parametrize("sig", ["TERM", "KILL"])
def test_the_launchers_signal_or_death_stops_its_jobs_and_the_rerun_resumes(tmp_path, sig):
    """The jobs run under Submitit's controller processes, which outlive the launcher: each job
    follows the launcher itself and stops cleanly when it goes (its lock released, its
    checkpoint kept); the same command run again resumes both runs to the metrics of an
    uninterrupted one."""
    args = ["task=synthetic", "batch=8", f"iterations={LONG}", "checkpoint_every=5", "progress=false"]
    proc = start_cli(*SUBMITIT, *args, "seed=0,1", f"out={tmp_path / 'out'}")
    label = tmp_path / "out" / "synthetic" / "mi_em"
    try:
        deadline, workers = time.time() + 600, {}
        while time.time() < deadline and proc.poll() is None and not (
                len(workers) == 2 and all((label / f"seed{s}" / "checkpoint.npz").exists() for s in (0, 1))):
            workers.update(owner_pids(label, (0, 1)))
            time.sleep(0.2)
        assert len(workers) == 2 and proc.pid not in workers.values(), (workers, proc.poll())
        proc.send_signal(getattr(signal, "SIG" + sig))
        _, err = proc.communicate(timeout=120)
        if sig == "KILL":
            assert proc.returncode == -signal.SIGKILL
        else:
            assert proc.returncode == 130 and stderr_lines(err)[-1] == "interrupted; rerun the same command to resume", err
        wait_until_gone(workers.values(), 120)
        assert not any(alive(pid) for pid in workers.values()), "a job outlived its launcher"
        assert not any(lock_held(label / f"seed{s}.lock") for s in (0, 1))
        assert not any((label / f"seed{s}" / "summary.json").exists() for s in (0, 1)), "a run finished before the signal"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    done = [len(metrics(label / f"seed{s}")) for s in (0, 1)]
    again = run_cli(*SUBMITIT, *args, "seed=0,1", f"out={tmp_path / 'out'}", timeout=900)
    assert again.returncode == 0, again.stderr[-3000:]
    straight = run_cli("-m", *args, "seed=0,1", f"out={tmp_path / 'straight'}", timeout=900)  # Hydra's basic launcher
    assert straight.returncode == 0, straight.stderr[-3000:]
    for s in (0, 1):
        resumed = metrics(label / f"seed{s}")
        assert len(resumed) == LONG and len(resumed) > done[s]
        assert resumed == metrics(tmp_path / "straight" / "synthetic" / "mi_em" / f"seed{s}")


@pytest.mark.slow
def test_a_job_killed_without_a_result_is_one_line_and_status_3_the_others_count(tmp_path):
    """SIGKILL one job's process (as a node's out-of-memory killer would): Submitit's wait ends
    in its error, which is one line naming that job (no traceback), the job that finished is its
    done line, the status is 3, and the rerun resumes the killed run from its checkpoint."""
    args = ["task=synthetic", "batch=8", f"iterations={LONG}", "checkpoint_every=5", "progress=false", f"out={tmp_path}"]
    proc = start_cli(*SUBMITIT, *args, "seed=0,1")
    run = tmp_path / "synthetic" / "mi_em" / "seed1"
    try:
        deadline, pid = time.time() + 600, None
        while time.time() < deadline and proc.poll() is None and not (pid and (run / "checkpoint.npz").exists()):
            try:
                pid = json.loads((tmp_path / "synthetic" / "mi_em" / "seed1.owner").read_text())["pid"]
            except (OSError, ValueError, KeyError):
                pass
            time.sleep(0.2)
        assert pid and pid != proc.pid, proc.poll()
        os.kill(pid, signal.SIGKILL)
        _, err = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 3, err[-3000:]
    lines = [line.split(" (its log: ")[0] for line in stderr_lines(err)]
    assert lines[0] == "[synthetic/mi_em/seed0] done", err[-3000:]
    assert len(lines) == 2 and lines[1].startswith("error: [synthetic/mi_em/seed1] its job ended without a result ("), err[-3000:]
    assert lines[1].endswith("); rerun the same command to resume")
    assert not (run / "summary.json").exists() and not lock_held(run.parent / "seed1.lock")
    done = len(metrics(run))
    again = run_cli(*SUBMITIT, *args, "seed=0,1", timeout=900)
    assert again.returncode == 0, again.stderr[-3000:]
    assert len(metrics(run)) == LONG > done and (run / "summary.json").exists()


def test_a_submitit_multirun_is_checked_whole_before_any_job(tmp_path, capsys, fake):
    """Its options are Hydra's launcher options, checked as joblib's; a bad one is one line."""
    from _fake_search import cli_run

    from mjx_mips.experiment.cli import validate_all

    jobs = validate_all([*SUBMITIT, "hydra.launcher.cpus_per_task=2", "task=synthetic", "seed=0,1", "n_seeds=3", f"out={tmp_path}"])
    assert [(j.run.seed, j.run.n_seeds) for j in jobs] == [(0, 3), (1, 3)]
    status, lines = cli_run(capsys, *SUBMITIT, "hydra.launcher.nosuch=3", "task=synthetic", f"out={tmp_path / 'x'}")
    assert status == 2 and len(lines) == 1 and "Could not override 'hydra.launcher.nosuch'" in lines[0]
    assert fake == [] and not (tmp_path / "x").exists()


def test_a_job_follows_the_launcher_that_started_it_through_another_process(tmp_path):
    """A worker that the launcher started through a process between them (Submitit's controller)
    sees the launcher among its ancestors; a process of the same pid on another host (a cluster's
    node: the scheduler started the job there), or any other process, is not its launcher, and
    the job is left to its scheduler's signals."""
    import socket
    import subprocess
    import sys

    check = ("import os, sys; from mjx_mips.experiment.cli import _launched_by; h, p = sys.argv[1], int(sys.argv[2]); "
             "print(_launched_by((h, p)), _launched_by((h + '-other-node', p)), _launched_by((h, os.getpid() + 10**6)))")
    child = f"import subprocess, sys; print(subprocess.run([sys.executable, '-c', {check!r}, *sys.argv[1:]], " \
            "capture_output=True, text=True).stdout.strip())"
    out = subprocess.run([sys.executable, "-c", child, socket.gethostname(), str(os.getpid())], capture_output=True,
                         text=True, timeout=120)
    assert out.stdout.strip() == "True False False", out.stderr[-2000:]


def test_a_scheduler_stopping_a_job_is_resumable_not_a_bug():
    """Submitit raises UncompletedJobError in the job when its time limit comes (its USR2 handler):
    status 130 and the rerun line, not 1 and a traceback hint."""
    from submitit.core.utils import UncompletedJobError

    from mjx_mips.experiment.cli import failure

    status, line = failure(UncompletedJobError("Job not requeued because: timed-out too many times."))
    assert status == 130 and line == ("stopped by its scheduler (the job's time limit, hydra.launcher.timeout_min, or a "
                                      "preemption); rerun the same command to resume")


def test_a_jobs_status_and_line_go_where_every_node_sees_them(tmp_path):
    """A Submitit sweep's jobs report into the sweep's folder (out=, shared by a cluster's nodes),
    each its status and its one line, read back as they were written; another launcher's into a
    temporary folder of this host. A report that cannot be written (a folder a node lacks) is
    skipped, not an error: the launcher falls back on the run folders."""
    from mjx_mips.experiment.cli import _report, _reported, job_reports_folder

    shared = job_reports_folder(str(tmp_path))
    assert os.path.dirname(shared) == str(tmp_path / ".submitit")
    _report(shared, 0, 0, "[synthetic/mi_em/seed0..1] done (its log: /x/0_0_log.err)")
    _report(shared, 3, 5, "error: [synthetic/mi_em/seed3] damaged")
    _report(shared, 4, 130)
    assert _reported(shared) == {0: (0, "[synthetic/mi_em/seed0..1] done (its log: /x/0_0_log.err)"),
                                 3: (5, "error: [synthetic/mi_em/seed3] damaged"), 4: (130, "")}
    local = job_reports_folder(None)
    try:
        assert not local.startswith(str(tmp_path)) and _reported(local) == {}
    finally:
        os.rmdir(local)
    _report(str(tmp_path / "not-on-this-node"), 1, 0, "x")
    assert not (tmp_path / "not-on-this-node").exists()
