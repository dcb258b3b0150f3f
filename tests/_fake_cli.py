"""`python sweeps/run.py ARGS` in this process, as a user runs it (its Ctrl-C handling, exit
statuses and files), with the search of tests/_fake_search.py (nothing simulated or compiled),
and optionally a fault of the test's choosing:

    python tests/_fake_cli.py [--kill POINT SIGNAL] [--gc-interrupt FILE MARKER] -- ARGS

--kill POINT SIGNAL   send SIGNAL (KILL or INT) to this process at POINT, a step of the run
                      folder's writes (KILL_POINTS); with INT, the handler's KeyboardInterrupt
                      is raised right there, in place of the step
--gc-interrupt FILES MARKER  once one of FILES (os.pathsep between) exists, SIGINT this process from inside a garbage
                      collector callback, where the KeyboardInterrupt is dropped by Python
                      (MARKER is written when it was raised there)
"""
import gc
import os
import pathlib
import runpy
import shutil
import signal
import sys

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

# Each point: (the function, a test of its arguments, before or after the call). The swap of an
# overwrite=true run: its config.yaml into seed0.partial, seed0 -> seed0.old, seed0.partial ->
# seed0, seed0.old deleted (killed between two files of that deletion too); the atomic writes
# after it (a temp file written, not yet renamed).
KILL_POINTS = {
    "before-partial-config": ("replace", lambda a: a[1].endswith("seed0.partial/config.yaml"), "before"),
    "before-old-out": ("replace", lambda a: a[1].endswith("/seed0.old"), "before"),
    "before-partial-in": ("replace", lambda a: a[0].endswith("/seed0.partial") and a[1].endswith("/seed0"), "before"),
    "before-old-deleted": ("rmtree", lambda a: a[0].endswith("/seed0.old"), "before"),
    "old-half-deleted": ("unlink-in-old", lambda a: True, "after"),
    "after-old-deleted": ("rmtree", lambda a: a[0].endswith("/seed0.old"), "after"),
    "in-checkpoint-write": ("replace", lambda a: a[1].endswith("/seed0/checkpoint.npz"), "before"),
    "in-summary-write": ("replace", lambda a: a[1].endswith("/seed0/summary.json"), "before"),
    "in-owner-write": ("replace", lambda a: a[1].endswith("/seed0.owner"), "before"),
}


def _install_kill(point: str, signame: str) -> None:
    func, matches, when = KILL_POINTS[point]
    sig = getattr(signal, "SIG" + signame)
    real_replace, real_rmtree, real_unlink = os.replace, shutil.rmtree, os.unlink
    deleting_old, fired = [], []

    def fire() -> None:
        if fired:
            return  # once: not again in the repair that follows a SIGINT
        fired.append(True)
        os.kill(os.getpid(), sig)  # SIGKILL: gone here
        for _ in range(10000):  # SIGINT: its handler raises here, at the next bytecode
            pass

    def replace(*a, **kw):
        hit = func == "replace" and matches([str(x) for x in a])
        if hit and when == "before":
            fire()
        out = real_replace(*a, **kw)
        if hit and when == "after":
            fire()
        return out

    def rmtree(path, *a, **kw):
        hit = func == "rmtree" and matches([str(path)])
        if hit and when == "before":
            fire()
        deleting_old.append(str(path).endswith("/seed0.old"))
        try:
            out = real_rmtree(path, *a, **kw)
        finally:
            deleting_old.pop()
        if hit and when == "after":
            fire()
        return out

    def unlink(*a, **kw):
        out = real_unlink(*a, **kw)
        if func == "unlink-in-old" and deleting_old and deleting_old[-1]:
            fire()
        return out

    os.replace, shutil.rmtree, os.unlink = replace, rmtree, unlink


def _install_gc_interrupt(trigger: str, marker: str) -> None:
    fired = []

    def callback(phase, info) -> None:
        if fired or phase != "stop" or not any(os.path.exists(t) for t in trigger.split(os.pathsep)):
            return
        fired.append(True)
        try:
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(10000):  # the handler runs at the next bytecode, here
                pass
        except KeyboardInterrupt:
            pathlib.Path(marker).write_text("KeyboardInterrupt raised in a gc callback\n")
            raise  # ... and dropped by the garbage collector

    gc.callbacks.append(callback)


def main() -> None:
    argv = sys.argv[1:]
    split = argv.index("--")
    options, args = argv[:split], argv[split + 1:]
    if options[:1] == ["--kill"]:
        _install_kill(options[1], options[2])
    elif options[:1] == ["--gc-interrupt"]:
        _install_gc_interrupt(options[1], options[2])
    import pytest

    from _fake_search import patch

    patch(pytest.MonkeyPatch())
    run_py = HERE.parent / "sweeps" / "run.py"
    sys.argv = [str(run_py)] + args
    runpy.run_path(str(run_py), run_name="__main__")


if __name__ == "__main__":
    main()
