"""Helpers for tests that run `python sweeps/run.py` and the other commands as a user would, in a subprocess: started, interrupted, killed at a write (tests/_kill_at_write.py)."""
import json
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
RUN = [sys.executable, str(ROOT / "sweeps" / "run.py")]
ENV = dict(os.environ, JAX_PLATFORMS="cpu", PYTHONUNBUFFERED="1")


def _explicit_out(args) -> list:
    """A test's command line names its out= (a tmp folder): the default runs/ may hold a user's runs."""
    if not any(str(a).startswith("out=") for a in args):
        raise ValueError(f"give the command line an out= in the test's tmp folder: {args}")
    return RUN + [str(a) for a in args]


def run_cli(*args, timeout=600, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(_explicit_out(args), capture_output=True, text=True, timeout=timeout, env=ENV, cwd=ROOT, **kw)


def start_cli(*args, **kw) -> subprocess.Popen:
    return subprocess.Popen(_explicit_out(args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=ENV, cwd=ROOT, **kw)


def alive(pid: int) -> bool:
    """Whether process pid still runs (a zombie has stopped: only its exit status is left to collect)."""
    try:
        state = pathlib.Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0]
    except OSError:
        return False
    return state != "Z"


def lock_held(lock: pathlib.Path) -> bool:
    """Whether some process holds the flock of a run's lock file."""
    import fcntl

    fd = os.open(lock, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return False
    except BlockingIOError:
        return True
    finally:
        os.close(fd)


def owner_pids(label: pathlib.Path, seeds) -> dict[int, int]:
    """{seed: pid} of the seeds under label whose owner record (<label>/seed<s>.owner, written by
    the process running that seed) can be read now."""
    pids = {}
    for s in seeds:
        try:
            pids[s] = json.loads((label / f"seed{s}.owner").read_text())["pid"]
        except (OSError, ValueError, KeyError):
            pass
    return pids


def wait_until_gone(pids, timeout: float) -> None:
    """Wait up to timeout seconds for every process of pids to stop."""
    deadline = time.time() + timeout
    while any(alive(pid) for pid in pids) and time.time() < deadline:
        time.sleep(0.2)


TIMING = {"t_rollout_ms", "t_update_ms", "t_iter_ms", "run_id"}  # what differs between two runs of one configuration


def metrics(folder: pathlib.Path) -> list[dict]:
    """The metrics of a run folder without the wall-clock fields and the run id."""
    rows = [json.loads(line) for line in (folder / "metrics.jsonl").read_text().splitlines()]
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rows]


def stderr_lines(err) -> list[str]:
    """A process's stderr (bytes or text) as its lines, the surrounding blank ones dropped."""
    return (err.decode() if isinstance(err, bytes) else err).strip().splitlines()


def startup_seconds() -> float:
    """Seconds Python takes to start (its site module: .pth files) before a script's first
    statement runs. A signal before then is the interpreter's: it dies of SIGINT, or reports a
    fatal error in the site module, and no script can handle that."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "pass"], env=ENV, check=True)
    return time.perf_counter() - t0


def before_the_script(status: int, lines: list[str], sig: int) -> bool:
    """Whether a process sent sig got it before its script's first statement ran: that outcome is
    Python's own and no script can change it. It dies of sig; or, for SIGINT landing between the
    site module and the script's first bytecode, it prints a bare KeyboardInterrupt, or a fatal
    error in site, and exits 1. Any other outcome (a crash of another signal included) is the script's."""
    if status == -sig:
        return True
    return sig == signal.SIGINT and status == 1 and (lines == ["KeyboardInterrupt"]
                                                    or any(line.startswith("Fatal Python error") for line in lines))


def signal_after_start(start, sig: int, delay: float, startup: float, tries: int = 5):
    """Start a process (start() -> Popen) and send it sig `delay` seconds after its script's first
    statement. -> (status, stderr lines). Python's start-up is measured once (startup_seconds), but
    a child of a loaded machine (xdist workers beside it) starts slower: a signal that landed
    before the script (before_the_script) is sent again to a new process with twice the margin.
    A script that never handles the signal still fails: every try ends the interpreter's way."""
    margin = 2 * startup
    for _ in range(tries):
        proc = start()
        time.sleep(margin + delay)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=300)
        status, lines = proc.returncode, stderr_lines(err)
        if not before_the_script(status, lines, sig):
            return status, lines
        margin *= 2
    raise AssertionError(f"every signal landed before the script's first statement (last margin {margin / 2:.2f} s): "
                         f"status {status}, stderr {lines}")


def unprivileged() -> list[str]:
    """A command prefix under which file permissions hold: none for a user; for root (whom
    permissions do not stop) a user namespace without a mapping of root. Skips where neither works."""
    import shutil

    import pytest

    if os.geteuid() != 0:
        return []
    if shutil.which("unshare") and subprocess.run(["unshare", "--user", "true"], capture_output=True).returncode == 0:
        return ["unshare", "--user"]
    pytest.skip("running as root, and no user namespace to drop root's permission override in")


def skip_only_without_gl(why: str) -> None:
    """Skip a test that needs an OpenGL context (why: what failed), but only where there is no GL
    at all: a machine with a GL library (CI: Mesa's EGL) or a display must render, so there the
    failure fails the test."""
    import ctypes.util

    import pytest

    has_gl = ctypes.util.find_library("EGL") or ctypes.util.find_library("OSMesa") or os.environ.get("DISPLAY")
    assert not has_gl, f"a GL backend is installed but none opened a context: {why}"
    pytest.skip(why)


# ---- the study commands as processes: interrupted, killed at a write (tests/_kill_at_write.py)
KILL_AT_WRITE = pathlib.Path(__file__).resolve().parent / "_kill_at_write.py"
STUDY_RESUME = "interrupted; rerun the same command to resume"  # mi_study's line, sweeps/run.py's
COMMANDS = sorted(p.stem for p in (ROOT / "mjx_mips" / "commands").glob("*.py") if p.stem not in ("__init__", "common"))


def script(name: str) -> str:
    return str(ROOT / "sweeps" / f"{name}.py")


def entries_under(folder: pathlib.Path) -> list[str]:
    """Everything under folder (hidden files, i.e. temporaries, included), relative; [] if it is not there."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*")) if folder.exists() else []


def tree_of(root: pathlib.Path) -> dict[str, bytes | str | None]:
    """Everything under root, links not followed: a file's bytes, a link's target ("-> target"),
    None for a folder, by path relative to root."""
    out = {}
    for folder, dirs, files in os.walk(root):
        for name in dirs + files:
            path = pathlib.Path(folder, name)
            key = str(path.relative_to(root))
            out[key] = f"-> {os.readlink(path)}" if path.is_symlink() else (None if path.is_dir() else path.read_bytes())
    return out


def temporaries_in(folder: pathlib.Path) -> list[str]:
    return sorted(p.name for p in folder.glob(".*.tmp*"))


def interrupt(cwd: pathlib.Path, startup: float, delay: float, name: str, *args, sig=signal.SIGTERM,
              env=ENV) -> tuple[int, list[str]]:
    """Start `python sweeps/<name>.py args`, send it sig `delay` seconds after its first statement
    (_cli.signal_after_start). -> (status, stderr lines)."""
    return signal_after_start(lambda: subprocess.Popen([sys.executable, script(name), *map(str, args)], stdout=subprocess.PIPE,
                                                       stderr=subprocess.PIPE, env=env, cwd=cwd), sig, delay, startup)


# JAX's persistent compilation cache, the session's (conftest.py): a command that does not turn it
# on itself (export.py) then compiles its programs once for all its processes here
CACHED = dict(ENV, JAX_COMPILATION_CACHE_DIR=ENV["MJX_MIPS_CACHE"]) if "MJX_MIPS_CACHE" in ENV else ENV


def run_script(argv: list, cwd: pathlib.Path, kill_at: int | None = None) -> subprocess.CompletedProcess:
    """`python <argv>` (argv[0] a script), or under tests/_kill_at_write.py, SIGKILLed at its kill_at-th write."""
    harness = [str(KILL_AT_WRITE), "--nth", str(kill_at), "--"] if kill_at else []
    return subprocess.run([sys.executable, *harness, *map(str, argv)], capture_output=True, text=True, env=CACHED, cwd=cwd,
                          timeout=600)


def outputs_in(folder: pathlib.Path) -> dict[str, bytes]:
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
    r = run_script(command(old, "old"), tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    before = untimed(outputs_in(old))
    assert before and not temporaries_in(old)
    for n in writes:
        out = tmp_path / f"kill{n}"
        shutil.copytree(old, out)
        r = run_script(command(out, "new"), tmp_path, kill_at=n)
        assert r.returncode == -signal.SIGKILL, (n, r.returncode, r.stderr[-3000:])
        killed, (dead,) = untimed(outputs_in(out)), temporaries_in(out)
        dead_bytes = untimed({dead: (out / dead).read_bytes()})[dead]
        r = run_script(command(out, "new"), tmp_path)
        assert r.returncode == 0, r.stderr[-3000:]
        after = untimed(outputs_in(out))
        assert not temporaries_in(out), n  # the dead writer's temporary removed
        assert set(killed) == set(after) == set(before), n
        assert [k for k in before if before[k] == after[k]] == [], n  # old and new differ everywhere: the checks say something
        for name in before:
            assert killed[name] in (before[name], after[name]), (n, name)  # never torn
        target = dead[1:].rsplit(".tmp", 1)[0]
        assert killed[target] == before[target], n  # the killed write left its file as it was
        assert dead_bytes == after[target], n  # the temporary held the whole new file
        written = [k for k in before if killed[k] == after[k]]
        assert len(written) == n - 1, (n, written)  # the writes before it landed, whole
