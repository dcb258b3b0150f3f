"""The errors a run and its files raise, each with the exit status sweeps/run.py ends with, and the
one-line message of a damaged file (`damaged`)."""
from __future__ import annotations

import pathlib


class RunError(RuntimeError):
    """The run cannot go on; the message (one line) says why. exit_status: what the CLI exits with."""

    exit_status = 3


class Busy(RunError):
    """Another live process is writing this run."""

    exit_status = 4


class Damaged(RunError):
    """A file of the run folder does not parse or contradicts another; nothing was deleted."""

    exit_status = 5


class Unwritable(RunError):
    """A run folder with work to do cannot be written (a read-only file system, no permission)."""

    exit_status = 6


class NotARun(RunError):
    """A folder that is not a run folder, or lacks what was asked of it; the message names it."""

    exit_status = 2


def damaged(path: pathlib.Path, why: str) -> Damaged:
    """The one line of a damaged run file: where, why, and what starts the run again."""
    return Damaged(f"{path} {why}; overwrite=true starts this run again")


def why_damaged(e: BaseException) -> str:
    """"is damaged (<error>: <its first line>)", the why of `damaged` for an exception a read or parse raised."""
    first = str(e).splitlines()[0] if str(e) else ""
    return f"is damaged ({type(e).__name__}: {first})" if first else f"is damaged ({type(e).__name__})"

