"""Run a script as `python <script> <args...>` would, killed (SIGKILL) at its Nth atomic write:
after the write's temporary file holds the whole new contents, before the rename that puts it in
place, so that what a kill at the worst instant leaves can be checked.

    python tests/_kill_at_write.py --nth N -- <script path> <args...>
    python tests/_kill_at_write.py --nth-unlink N SIGNAL -- <script path> <args...>

The second form signals the script (KILL, TERM or INT) right after its Nth os.unlink instead (a
deletion half done: sweeps/pack.py's removal of a folder).

store.atomic_write is replaced before the script runs, so the script and everything it imports
(lazily, `from mjx_mips.experiment.store import atomic_write` inside a function, or at import
time, as switch_timing does) bind the replacement; store.atomic_savefig looks atomic_write up in
the store module's globals, so each PNG it writes is counted as a write too. Writes 1 .. N - 1 go
through the real atomic_write. N = 0: no kill (the writes counted, nothing else changed).
"""
import os
import pathlib
import runpy
import signal
import sys


def main() -> None:
    argv = sys.argv[1:]
    if len(argv) >= 5 and argv[0] == "--nth-unlink" and argv[3] == "--":
        _signal_at_unlink(int(argv[1]), getattr(signal, "SIG" + argv[2]))
        return _run(argv[4], argv[5:])
    if len(argv) < 4 or argv[0] != "--nth" or argv[2] != "--":
        sys.exit("usage: python tests/_kill_at_write.py --nth N | --nth-unlink N SIGNAL -- <script path> <args...>")
    nth, script, args = int(argv[1]), argv[3], argv[4:]

    from mjx_mips.experiment import store

    real = store.atomic_write
    assert store.atomic_savefig.__globals__ is vars(store)  # atomic_savefig calls the patched one
    calls = [0]

    def atomic_write(path, data: bytes) -> None:
        calls[0] += 1
        if calls[0] != nth:
            return real(path, data)
        path = pathlib.Path(path)
        tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")  # atomic_write's own temporary name
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.kill(os.getpid(), signal.SIGKILL)  # before the rename: the old file stays, the temporary is left

    store.atomic_write = atomic_write
    _run(script, args)


def _signal_at_unlink(nth: int, sig: int) -> None:
    """os.unlink replaced: the Nth call deletes its file, then the process gets sig (SIGTERM and
    SIGINT: the script's handler raises at the next bytecode, inside the deletion's loop)."""
    real, calls = os.unlink, [0]

    def unlink(path, *a, **kw):
        real(path, *a, **kw)
        calls[0] += 1
        if calls[0] == nth:
            os.kill(os.getpid(), sig)
            for _ in range(10000):  # the handler's KeyboardInterrupt is raised here
                pass

    os.unlink = unlink


def _run(script: str, args: list[str]) -> None:
    sys.argv = [script, *args]
    sys.path[0] = str(pathlib.Path(script).resolve().parent)  # as `python <script>` sets it
    runpy.run_path(script, run_name="__main__")


if __name__ == "__main__":
    main()
