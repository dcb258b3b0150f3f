"""What the commands share: a command line whose errors are one line (Parser, Refused, fail), a
run folder loaded or refused in one line (open_run), and a report printed and written whole
(print_and_write).

Exit statuses as sweeps/run.py's: 2 bad input (an option, a folder that is not a run, a run without
a checkpoint, a task these scripts cannot use), 5 a damaged run folder, 6 a file that could not be
written.
"""
from __future__ import annotations

import argparse
import pathlib
import sys

BAD_INPUT, DAMAGED, CANNOT_WRITE = 2, 5, 6


class Refused(Exception):
    """Bad input or a damaged run: the message is one line, exit_status what the script exits with."""

    def __init__(self, message: str, exit_status: int = BAD_INPUT):
        super().__init__(message)
        self.exit_status = exit_status


class Parser(argparse.ArgumentParser):
    """argparse whose errors raise Refused (one line, exit status 2) instead of printing the usage
    and exiting: the scripts' `main` returns every failure as a status."""

    def error(self, message):
        raise Refused(message)

    def parse(self, argv):
        """parse_args(argv). Raises Refused."""
        return self.parse_args(argv)


def non_negative(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"{n} must be >= 0")
    return n


def prng_seed(text: str) -> int:
    """A seed for jax.random.PRNGKey: 0 <= seed < 2**32 (it keeps 32 bits, so a larger one would
    draw another seed's samples)."""
    from mjx_mips.experiment.config import SEED_LIMIT

    n = non_negative(text)
    if n >= SEED_LIMIT:
        raise argparse.ArgumentTypeError(f"{n} must be < 2**32 = {SEED_LIMIT} (PRNGKey keeps 32 bits: it would repeat seed {n % SEED_LIMIT})")
    return n


def positive(text: str) -> int:
    n = non_negative(text)
    if n < 1:
        raise argparse.ArgumentTypeError(f"{n} must be >= 1")
    return n


def open_run(folder, physics: bool = False):
    """load_run(folder), its failures as Refused (NotARun / a setting no longer allowed: 2,
    Damaged: 5). physics: refuse a task without a physics model."""
    from mjx_mips.experiment.results import load_run
    from mjx_mips.experiment.store import Damaged, RunError
    from mjx_mips.validation import ConfigError

    try:
        run = load_run(folder)
    except Damaged as e:
        raise Refused(str(e).splitlines()[0], DAMAGED) from None
    except (RunError, ConfigError) as e:
        raise Refused(str(e).splitlines()[0]) from None
    if physics:
        require_physics(run, folder)
    return run


def require_physics(run, folder) -> None:
    """Refuse a run whose task has no physics model (this imports mujoco). Raises Refused."""
    if run.task.load_model() is None:
        raise Refused(f"{folder}: task {run.task.name!r} has no physics model")


def run_name(run) -> str:
    """<task>/<label>/seed<k> of a loaded run."""
    return run.experiment.name


def fail(e: Refused) -> int:
    print(f"error: {e}", file=sys.stderr)
    return e.exit_status


def cannot_write(out, why: OSError | str, folder: bool = False) -> Refused:
    """The one line (status 6) of an --out that cannot be written: why an OSError (its strerror) or
    words; folder: --out names the folder the command writes into."""
    if isinstance(why, OSError):
        why = why.strerror or why
    return Refused(f"cannot write {'into ' if folder else ''}--out={out}: {why}", CANNOT_WRITE)


def check_file_out(out) -> None:
    """Refuse (cannot_write) an --out file that is a folder or whose folder does not exist, before
    the work that would be lost. Raises Refused."""
    path = pathlib.Path(out)
    if path.is_dir() or not path.parent.is_dir():
        raise cannot_write(out, "it is a folder" if path.is_dir() else f"{path.parent} is not a folder")


def print_and_write(text: str, out: str | None) -> None:
    """A report to stdout and, if `out` is given, atomically to that file (no half-written file)."""
    print(text)
    if out:
        from mjx_mips.experiment.store import atomic_write

        atomic_write(pathlib.Path(out), text.encode())


def write_report(text: str, out: str | None) -> int:
    """A command's last step: stop on an interrupt recorded during a lazy import (before writing
    anything), then print_and_write, its OSError as cannot_write's one line. -> exit status."""
    from mjx_mips.experiment import interrupts

    interrupts.check()
    try:
        print_and_write(text, out)
    except OSError as e:
        return fail(cannot_write(out, e))
    return 0
