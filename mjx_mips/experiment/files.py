"""File primitives: a file written whole or not at all, a file read only if it is a regular one
of a bounded size. They know nothing of runs; every writer and reader of the package goes through
them (`store.atomic_write` is the same function, re-exported).
"""
from __future__ import annotations

import errno
import glob
import os
import pathlib
import re
import stat

TEMP_FILE = re.compile(r"^\..+\.tmp\d+$")  # what atomic_write leaves behind when killed


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, another user's
        return True
    return True


def remove_stale_temporaries(path: pathlib.Path) -> None:
    """Delete the temporary files atomic_write left beside path when a process was killed before
    its rename (.<name>.tmp<pid> of a pid no longer alive); a live writer's is left alone."""
    for old in path.parent.glob(f".{glob.escape(path.name)}.tmp*"):
        pid = old.name.rsplit(".tmp", 1)[-1]
        if pid.isdigit() and int(pid) != os.getpid() and not _pid_alive(int(pid)):
            old.unlink(missing_ok=True)


# The largest file read from a run folder: metrics.jsonl of about a million iterations, a
# checkpoint of a ProMP of 10000 weights. Larger is no run's file, and reading it whole (as every
# reader here does) could take the memory.
MAX_FILE_BYTES = 2**30


def open_regular(path):
    """path (links followed) opened for reading in binary, a regular file, and its size: -> (file,
    bytes). Raises OSError (its message one line) for anything else: a named pipe would block a
    read until some process wrote to it, a device such as /dev/zero would be read until memory
    ran out. Opened without blocking, so a pipe is refused at once."""
    f = open(os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC), "rb")  # closes the descriptor
    try:
        st = os.fstat(f.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise OSError("not a regular file (a pipe, device or socket is never read)")
    except BaseException:
        f.close()
        raise
    return f, st.st_size


def read_regular(path, limit: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of path (links followed), a regular file of at most `limit` bytes
    (`open_regular`). Raises OSError (its message one line) for anything else. Only what the file
    holds is allocated, never `limit` bytes up front (a reader under an address-space limit reads
    small files whatever the limit). A member of a packed root (packed.PackedPath) is read from
    its archive, with the same checks."""
    reader = getattr(path, "read_limited", None)
    if reader is not None:  # duck-typed: packed.py reads its archives with this function
        return reader(limit)
    too_big = OSError(f"larger than {limit} bytes, more than a file of its kind holds")
    f, size = open_regular(path)
    with f:
        if size > limit:
            raise too_big
        parts = [f.read(size + 1)]  # one more: a file that grew since its fstat
        got = len(parts[0])
        while got > size and got <= limit:  # it grew: read on in bounded pieces, up to one past the limit
            more = f.read(min(2**20, limit + 1 - got))
            if not more:
                break
            parts.append(more)
            got += len(more)
    if got > limit:
        raise too_big
    return b"".join(parts)


def sync_folder(folder) -> None:
    """fsync a folder, so that the renames and deletions in it so far survive a power loss (a
    file's own fsync does not make its new name durable)."""
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def check_replaceable(path: pathlib.Path) -> None:
    """Raise OSError where path names a device, a pipe or a socket, which a rename into place
    would replace (a folder is left to rename's own error)."""
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return
    if not (stat.S_ISREG(mode) or stat.S_ISLNK(mode) or stat.S_ISDIR(mode)):
        raise OSError(errno.EEXIST, f"{path} is not a regular file (a device, pipe or socket is never replaced)")


def atomic_write(path: pathlib.Path, data: bytes) -> None:
    """Write data to path so that readers see the old or the new file, never a partial one (a
    temporary file in the same folder, fsync, rename); what a killed earlier write left is removed.
    A path that is a device, a pipe or a socket is refused (OSError), not renamed over: `--out
    /dev/full` must not replace the device node."""
    check_replaceable(path)
    if path.parent.is_dir():
        remove_stale_temporaries(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise

