"""Run a script as `python <script> <args...>` would, killed (SIGKILL) at its Nth atomic write:
after the write's temporary file holds the whole new contents, before the rename that puts it in
place, so that what a kill at the worst instant leaves can be checked.

    python tests/_kill_at_write.py --nth N -- <script path> <args...>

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
    if len(argv) < 4 or argv[0] != "--nth" or argv[2] != "--":
        sys.exit("usage: python tests/_kill_at_write.py --nth N -- <script path> <args...>")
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
    sys.argv = [script, *args]
    sys.path[0] = str(pathlib.Path(script).resolve().parent)  # as `python <script>` sets it
    runpy.run_path(script, run_name="__main__")


if __name__ == "__main__":
    main()
