"""Signals, with real processes (issue 23, third pass): Ctrl-C at any instant from the start of
`python sweeps/run.py` is one line and exit status 130, even when Python drops the
KeyboardInterrupt, and the joblib launcher's workers report their statuses, stop with their
parent and never outlive it."""
import json
import os
import pathlib
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from _cli import ENV, alive, lock_held, owner_pids, run_cli, signal_after_start, start_cli, stderr_lines, wait_until_gone
from _fake_search import patch
from mjx_mips.experiment import cli
from mjx_mips.experiment.store import checkpoint_bytes

HERE = pathlib.Path(__file__).resolve().parent
INTERRUPTED = ("interrupted; rerun the same command to resume", "interrupted before any run started")
LONG = ["task=synthetic", "batch=8", "iterations=1000000", "checkpoint_every=50", "progress=false"]


# --------------------------------------------------------------------------- item 5


@pytest.mark.slow
@pytest.mark.parametrize("sig, delay", [("INT", 0.0), ("INT", 0.2), ("INT", 0.5), ("INT", 1.0), ("INT", 2.0),
                                        ("INT", 4.0), ("INT", 8.0), ("TERM", 1.0), ("TERM", 8.0)])
def test_ctrl_c_at_any_instant_is_one_line_and_status_130(tmp_path, startup, sig, delay):
    """From the first statement of sweeps/run.py through its imports, validation, compilation
    and the loop (where each delay lands depends on the machine: together they cover the start)."""
    status, lines = signal_after_start(lambda: start_cli(*LONG, f"out={tmp_path}"), getattr(signal, "SIG" + sig),
                                       delay, startup)
    assert status == 130 and len(lines) == 1 and lines[0] in INTERRUPTED, (status, lines)


def test_an_interrupted_command_leaves_with_its_output_flushed_and_no_finalisation(tmp_path):
    """interrupts.leave: what the process printed reaches its (buffered, piped) streams, the
    status is the one given, and nothing of Python's finalisation runs (no atexit handler, no
    destructor: finalising what an interrupt left half-built is what crashed), unless the process
    holds multiprocessing state."""
    script = ("import atexit, sys\n"
              "from mjx_mips.experiment import interrupts\n"
              "atexit.register(lambda: print('atexit ran'))\n"
              "class Noisy:\n"
              "    def __del__(self):\n"
              "        print('destructor ran')\n"
              "kept = Noisy()\n"
              "sys.stdout.write('printed before')\n"
              "sys.stderr.write('interrupted; rerun the same command to resume')\n"
              "interrupts.leave(130)\n"
              "print('after leave')\n")
    env = {k: v for k, v in ENV.items() if k != "PYTHONUNBUFFERED"}  # block-buffered pipes: flushing counts
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120)
    assert (proc.returncode, proc.stdout, proc.stderr) == (130, "printed before", INTERRUPTED[0])
    # A process with multiprocessing state (a joblib launcher's pool: named semaphores, children)
    # exits the usual way, whose hooks release that state: no semaphore is leaked.
    pooled = script.replace("import atexit, sys\n", "import atexit, sys\nimport multiprocessing\nlock = multiprocessing.Lock()\n")
    proc = subprocess.run([sys.executable, "-c", pooled], capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120)
    assert proc.returncode == 130 and proc.stdout.startswith("printed before") and "atexit ran" in proc.stdout, proc
    assert "after leave" not in proc.stdout and "leaked" not in proc.stderr, proc


def test_a_signal_while_a_finished_command_exits_leaves_its_status(tmp_path):
    """Once main has returned, the command's work is done and written, and SIGINT and SIGTERM are
    ignored through Python's exit: seen from an atexit handler (the exit's first step), both are
    SIG_IGN, and one sent there changes neither the status nor the output. Ignored, they stay
    ignored after the interpreter's own finalisation, which restores the default disposition of
    a Python handler: a SIGTERM in that last window (C++ teardown after the interpreter's) killed
    a finished replay.py without a word, status -15, in 2 of 15 tries."""
    for sig in ("SIGTERM", "SIGINT"):
        script = ("import atexit, os, signal, sys\n"
                  "from mjx_mips.experiment import interrupts\n"
                  "interrupts.install()\n"
                  "def at_exit():\n"
                  "    ignored = [signal.getsignal(s) == signal.SIG_IGN for s in (signal.SIGINT, signal.SIGTERM)]\n"
                  "    print('ignored' if all(ignored) else f'handled: {ignored}', flush=True)\n"
                  f"    os.kill(os.getpid(), signal.{sig})\n"
                  "atexit.register(at_exit)\n"
                  "interrupts.run_main(lambda: print('done') or 3)\n")
        r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=ENV, cwd=tmp_path, timeout=120)
        assert (r.returncode, r.stdout, r.stderr) == (3, "done\nignored\n", ""), (sig, r.returncode, r.stdout, r.stderr)


def test_a_commands_warnings_are_one_line_each(tmp_path):
    """A command's warning (load_runs' skipped folder, a library's) prints as "<Category>: <message>",
    without the file and source line of Python's default format."""
    script = ("import warnings\n"
              "from mjx_mips.experiment import interrupts\n"
              "interrupts.install()\n"
              "interrupts.run_main(lambda: warnings.warn('load_runs: skipped /x/seed0: damaged') or 0)\n")
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=ENV, cwd=tmp_path, timeout=120)
    assert (r.returncode, r.stderr) == (0, "UserWarning: load_runs: skipped /x/seed0: damaged\n")


def test_a_reader_closing_the_output_early_is_no_traceback(tmp_path):
    """`python sweeps/<command>.py ... | head -1`: the command's writes to the closed pipe end it
    quietly with 141 (a SIGPIPE death's status, as the shell's own tools report), no traceback."""
    script = ("from mjx_mips.experiment import interrupts\n"
              "interrupts.install()\n"
              "def main():\n"
              "    for i in range(10**6):\n"
              "        print('line', i)\n"
              "    return 0\n"
              "interrupts.run_main(main)\n")
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=ENV, cwd=tmp_path)
    assert proc.stdout.readline() == b"line 0\n"
    proc.stdout.close()  # the reader goes, as head does after its lines
    err = proc.stderr.read()
    assert (proc.wait(timeout=120), err) == (141, b"")


@pytest.mark.slow
def test_a_ctrl_c_that_python_drops_in_a_gc_callback_still_stops_the_run(tmp_path):
    """Python drops a KeyboardInterrupt raised in a garbage-collector callback (JAX has one):
    the recorded signal stops the run at its next iteration, with the same line and status."""
    out, marker = tmp_path / "out", tmp_path / "raised"
    label = out / "synthetic" / "mi_em"
    triggers = os.pathsep.join(str(label / f) for f in ("seed0.partial/metrics.jsonl", "seed0/metrics.jsonl"))
    proc = subprocess.run([sys.executable, str(HERE / "_fake_cli.py"), "--gc-interrupt", triggers, str(marker), "--",
                           *LONG, f"out={out}"], capture_output=True, text=True, env=ENV, cwd=tmp_path, timeout=600)
    assert proc.returncode == 130 and stderr_lines(proc.stderr) == [INTERRUPTED[0]], (proc.returncode, proc.stderr[-3000:])
    assert marker.read_text() == "KeyboardInterrupt raised in a gc callback\n"  # it was raised there, and dropped
    assert not (label / "seed0" / "summary.json").exists()


# --------------------------------------------------------------------------- item 9: the joblib launcher

JOBLIB = ["-m", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2", "seed=0,1"]


@pytest.mark.slow
def test_a_joblib_job_reports_its_own_exit_status(tmp_path, capsys, monkeypatch):
    """Damage that only the job finds (a checkpoint, digest and all, of another state's arrays):
    its 5 comes back from the worker as 5, the other job finishes."""
    args = ["task=synthetic", "batch=8", "iterations=2", "checkpoint_every=1", "progress=false", f"out={tmp_path}"]
    patch(monkeypatch, interrupt_at=1)
    assert cli.main([*args, "seed=1"]) == 130  # seed1: a checkpoint at iteration 1
    capsys.readouterr()
    folder = tmp_path / "synthetic" / "mi_em" / "seed1"
    with np.load(folder / "checkpoint.npz") as z:
        identity, run_id, rows = json.loads(str(z["config"])), str(z["run_id"]), str(z["rows_digest"])
    (folder / "checkpoint.npz").write_bytes(checkpoint_bytes({"other": np.zeros(3)}, 1, identity, run_id, rows))
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    r = run_cli(*JOBLIB, *args)
    assert r.returncode == 5, r.stderr[-3000:]
    assert "error: [synthetic/mi_em/seed1] " in r.stderr and "holds other arrays than this configuration's state" in r.stderr
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before
    assert (tmp_path / "synthetic" / "mi_em" / "seed0" / "summary.json").exists()




@pytest.mark.slow
@pytest.mark.parametrize("sig", ["TERM", "INT", "KILL"])
def test_a_joblib_parents_signal_or_death_stops_its_workers(tmp_path, sig):
    proc = start_cli(*JOBLIB, *LONG, f"out={tmp_path}")
    label = tmp_path / "synthetic" / "mi_em"
    try:
        deadline, workers = time.time() + 600, {}
        while len(workers) < 2 and time.time() < deadline and proc.poll() is None:
            workers.update(owner_pids(label, (0, 1)))
            time.sleep(0.2)
        assert len(workers) == 2 and proc.pid not in workers.values(), (workers, proc.poll())
        proc.send_signal(getattr(signal, "SIG" + sig))
        _, err = proc.communicate(timeout=120)
        if sig == "KILL":
            assert proc.returncode == -signal.SIGKILL
        else:
            assert proc.returncode == 130 and stderr_lines(err)[-1] == INTERRUPTED[0], (proc.returncode, stderr_lines(err)[-5:])
        wait_until_gone(workers.values(), 60)
        assert not any(alive(pid) for pid in workers.values()), "a worker outlived its parent"
        assert not any(lock_held(label / f"seed{s}.lock") for s in (0, 1))
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.mark.slow
@pytest.mark.parametrize("script, sig, delay", [("export", "INT", 0.3), ("export", "TERM", 3.0), ("replay", "TERM", 1.0),
                                                ("replay", "INT", 5.0)])
def test_the_user_commands_stop_in_one_line_with_status_130(tmp_path, startup, script, sig, delay):
    """export and replay (render and tabulate share the same two lines: interrupts.install at
    their top, interrupts.run_main at their end), a signal during their imports or their MJX
    work: one line, status 130, and no output file."""
    from _builders import fabricate_run

    run = fabricate_run(tmp_path / "runs", "viapoint")
    out = tmp_path / "out" / ("motion.npz" if script == "export" else "replay.md")
    # work that outlasts every delay: 20000 samples through MJX (28 s on 2 cores), 64 replayed
    # in MuJoCo C (15 s), each after an MJX compile
    samples = "20000" if script == "export" else "64"
    command = [sys.executable, str(HERE.parent / "sweeps" / f"{script}.py"), str(run), "--samples", samples, "--out", str(out)]
    status, lines = signal_after_start(lambda: subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                                                env=ENV, cwd=tmp_path),
                                       getattr(signal, "SIG" + sig), delay, startup)
    assert status != 0, f"{script} finished before the signal at {delay} s: give it more work"
    assert status == 130 and lines == ["interrupted"], (status, lines)
    assert not out.exists() and not (out.parent.exists() and any(out.parent.glob(".*.tmp*")))
