"""What the commands share: a command line whose errors are one line (Parser and its option
types, Refused, fail, one_line_refusals), a run folder loaded or refused in one line (open_run),
an --out checked before the work (check_file_out, check_folder_out, check_prefix_out: never
inside a run folder, refuse_inside_a_run), and a report printed and written whole
(print_and_write, write_report).

Exit statuses as sweeps/run.py's: 2 bad input (an option, a folder that is not a run, a run without
a checkpoint, a task these scripts cannot use, an --out inside a run folder), 5 a damaged run
folder, 6 a file that could not be written.
"""
from __future__ import annotations

import argparse
import functools
import math
import pathlib
import sys

from mjx_mips.experiment.errors import RunError

BAD_INPUT, DAMAGED, CANNOT_WRITE = 2, 5, 6


class Refused(Exception):
    """Bad input or a damaged run: the message is one line, exit_status what the script exits with."""

    def __init__(self, message: str, exit_status: int = BAD_INPUT):
        super().__init__(message)
        self.exit_status = exit_status


class Exit(Exception):
    """argparse's own exit (after --help) as the status main returns (one_line_refusals), not
    SystemExit: a command called from Python returns, as it does for every refusal."""

    def __init__(self, status: int):
        super().__init__(status)
        self.status = status


class Parser(argparse.ArgumentParser):
    """argparse whose errors raise Refused (one line, exit status 2) instead of printing the usage
    and exiting, and whose --help raises Exit(0) once printed: the scripts' `main` returns every
    outcome as a status, never SystemExit."""

    def error(self, message):
        raise Refused(message)

    def exit(self, status=0, message=None):
        if message:
            print(message, end="", file=sys.stderr)
        raise Exit(status)

    def parse(self, argv):
        """parse_args(argv). Raises Refused."""
        return self.parse_args(argv)


def one_line_refusals(main):
    """A command's main(argv) -> exit status, a Refused raised anywhere in it (Parser's errors
    included) returned as its one line and status, so that main can refuse where it finds the
    bad input, and so is a RunError of what it read (a packed root whose archive is damaged: 5);
    --help's Exit as its status (0)."""

    @functools.wraps(main)
    def checked(argv=None) -> int:
        try:
            return main(argv)
        except Refused as e:
            return fail(e)
        except RunError as e:  # a root or run read that is damaged (5), busy (4), not a run (2): its status
            return fail(Refused(str(e).splitlines()[0], e.exit_status))
        except Exit as e:
            return e.status

    return checked


def _at_least(text: str, least: int) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if n < least:
        raise argparse.ArgumentTypeError(f"{n} must be >= {least}")
    return n


def non_negative(text: str) -> int:
    return _at_least(text, 0)


def prng_seed(text: str) -> int:
    """A seed for jax.random.PRNGKey: 0 <= seed < 2**32 (it keeps 32 bits, so a larger one would
    draw another seed's samples)."""
    from mjx_mips.experiment.config import SEED_LIMIT

    n = non_negative(text)
    if n >= SEED_LIMIT:
        raise argparse.ArgumentTypeError(f"{n} must be < 2**32 = {SEED_LIMIT} (PRNGKey keeps 32 bits: it would repeat seed {n % SEED_LIMIT})")
    return n


def positive(text: str) -> int:
    return _at_least(text, 1)


def out_path(text: str) -> str:
    """An --out path: not empty (pathlib reads "" as the working directory, which the user did
    not name)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"{text!r} is empty: name the file or folder to write")
    return text


def in_path(text: str) -> str:
    """An input path (a root, a run folder, a file to read): not empty (pathlib reads "" as the
    working directory, which the user did not name) and without control characters (a newline
    would cut the one line that names it)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"{text!r} is empty: name the folder or file to read")
    if not text.isprintable():
        raise argparse.ArgumentTypeError(f"{text!r} holds a control character (a newline, a tab, ...)")
    return text


def batch_size(text: str) -> int:
    """A batch of rollouts K, as sweeps/run.py's batch= takes one (its check, one home:
    config.BATCH_RANGE: 2 <= K < 2**24, the MI's float32 counts exact)."""
    from mjx_mips.experiment.config import BATCH_RANGE
    from mjx_mips.validation import ConfigError, integer

    n = _at_least(text, BATCH_RANGE[0])
    try:
        return integer(*BATCH_RANGE)("", n)
    except ConfigError as e:
        raise argparse.ArgumentTypeError(f"{n} {e.allowed}") from None


def batch_sizes(text: str) -> tuple[int, ...]:
    """Comma-separated batches of rollouts ("1024,4096"), each a `batch_size`."""
    return tuple(batch_size(str(k)) for k in integers(text, 1))


def integers(text: str, least: int = 1) -> tuple[int, ...]:
    """Comma-separated integers, each >= least ("10,25,50"). Raises ArgumentTypeError."""
    parts = text.split(",")
    if not text or any(not p.strip() for p in parts):
        raise argparse.ArgumentTypeError(f"{text!r}: give comma-separated integers >= {least}, e.g. 10,25")
    return tuple(_at_least(p.strip(), least) for p in parts)


def positive_float(text: str) -> float:
    """A finite number > 0 as sweeps/run.py's settings take one (`validation.number`: within
    float32's range, at least its smallest normal number: the device computes in float32, where
    1e39 is inf and 1e-39 is 0). float() takes "nan" and "inf", which no option here means."""
    from mjx_mips.validation import ConfigError, number

    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(x) and x > 0):
        raise argparse.ArgumentTypeError(f"{text} must be a finite number > 0")
    try:
        return number(positive=True)("", x)
    except ConfigError as e:
        raise argparse.ArgumentTypeError(f"{text} {e.allowed}") from None


def rate(text: str) -> float:
    """A rate in (0, 1] (a success-rate threshold), as positive_float checks a number."""
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0 < x <= 1:  # NaN fails this too
        raise argparse.ArgumentTypeError(f"{text} must be a rate in (0, 1]")
    return positive_float(text)


# The largest input file a command reads whole (a benchmarks.json: ~1 KB a record; an --extra's
# Markdown): more is no such file's, and reading it could take the memory.
MAX_INPUT_BYTES = 2**26


def read_input(path, option: str | None = None, limit: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of an input file, a regular file of at most `limit` bytes (store.read_regular: a
    named pipe would block the command forever, /dev/zero fill its memory), or its one line,
    status 2: "<option> <path>: <why>". Raises Refused."""
    from mjx_mips.experiment.store import read_regular

    try:
        return read_regular(path, limit)
    except OSError as e:
        raise Refused(f"{option + ' ' if option else ''}{path}: {e.strerror or e}") from None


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


def refuse_packed_default(folder) -> None:
    """Refuse (status 2) the default output of a command that writes into the run's folder
    (export's, render's) where the run is one of a packed root: there is no folder to write
    into, and its archive is read, never written. Raises Refused."""
    from mjx_mips.experiment.packed import archive_of

    archive = archive_of(folder)
    if archive is not None:
        raise Refused(f"{folder} is a run of the packed root {archive}, which is read, never written: name an --out")


def require_physics(run, folder) -> None:
    """Refuse a run whose task has no physics model (this imports mujoco). Raises Refused."""
    if run.task.load_model() is None:
        raise Refused(f"{folder}: task {run.task.name!r} has no physics model")


def run_name(run) -> str:
    """<task>/<label>/seed<k> of a loaded run."""
    return run.experiment.name


def fail(e: Refused) -> int:
    """Print a refusal's one line. -> its exit status. After an interrupt recorded during a lazy
    import, the interrupt's KeyboardInterrupt instead (interrupts.check), whose one line
    interrupts.run_main prints: an interrupted command says that alone, not a refusal too."""
    from mjx_mips.experiment import interrupts

    interrupts.check()
    print(f"error: {e}", file=sys.stderr)
    return e.exit_status


def cannot_write(out, why: OSError | str, folder: bool = False) -> Refused:
    """The one line (status 6) of an --out that cannot be written: why an OSError (its strerror) or
    words; folder: --out names the folder the command writes into."""
    if isinstance(why, OSError):
        why = why.strerror or why
    return Refused(f"cannot write {'into ' if folder else ''}--out={out}: {why}", CANNOT_WRITE)


def check_file_out(out) -> None:
    """Refuse an --out file inside a run folder (refuse_inside_a_run), or one that is a folder or
    whose folder does not exist (cannot_write), before the work that would be lost. Raises Refused."""
    path = pathlib.Path(out)
    refuse_inside_a_run(out, path)
    if path.is_dir() or not path.parent.is_dir():
        raise cannot_write(out, "it is a folder" if path.is_dir() else f"{path.parent} is not a folder")
    refuse_special_file(out, path)


def refuse_special_file(out, path) -> None:
    """Refuse (cannot_write) an --out that names a device, a pipe or a socket, before the work:
    store.atomic_write refuses to rename over one, but only when the work is done. Raises Refused."""
    path = pathlib.Path(path)
    if path.exists() and not (path.is_file() or path.is_dir()):
        raise cannot_write(out, "it is not a regular file (a device, pipe or socket is never replaced)")


def refuse_inside_a_run(out, where, instead: str = "write beside runs") -> None:
    """Refuse (status 2) an --out whose file, or the folder it writes into, `where` is a run
    folder or lies inside one (its kept checkpoints, a staging copy; links followed): the files
    there are the run's, and a command writes beside runs. instead: what the line advises.
    Raises Refused."""
    from mjx_mips.experiment.store import enclosing_run

    if enclosing_run(where) is not None:
        raise Refused(f"--out={out}: {where} is inside a run folder, whose files are the run's; {instead}")


def check_folder_out(out) -> pathlib.Path:
    """The --out folder a command writes its files into: made, or the command refused
    (refuse_inside_a_run, cannot_write) before the work that would be lost. -> the Path. Raises
    Refused."""
    path = pathlib.Path(out)
    refuse_inside_a_run(out, path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise cannot_write(out, e, folder=True) from None
    return path


def check_prefix_out(out, suffixes=(".md", ".png")) -> pathlib.Path:
    """The --out of a command that writes <out>.md and <out>.png: its folder made, or the command
    refused (refuse_inside_a_run, cannot_write) before the work that would be lost. -> the Path.
    Raises Refused."""
    path = pathlib.Path(out)
    refuse_inside_a_run(out, path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise cannot_write(out, e) from None
    for target in (path.with_suffix(s) for s in suffixes):
        if target.is_dir():
            raise cannot_write(out, f"{target} is a folder")
    return path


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


# The most weight vectors a command draws besides the mean (--samples of export, replay, render).
# Every sampled array is [1 + n, T, w] float32 (w: joints, qpos, qvel, actuators or 3, per
# record): with 1 + n <= 2**16 rows and a row of T * w <= 2**15 values (the tasks here have at
# most 100 records x 7 joints = 700) each stays below 2**31 elements, so JAX's int32 indexing (x64
# is off) reaches every element, and the export of 2**16 rows is ~0.75 GB (11.4 KB a row on
# viapoint, ~25 KB a row at the peak of the MJX rollout). Far beyond it the allocation fails
# inside XLA, which aborts the process (`Check failed: buffer_.IsConcrete()`) instead of raising.
MAX_SAMPLES = 2**16 - 1


def sample_count(text: str) -> int:
    """--samples: 0 <= n <= MAX_SAMPLES (see there why)."""
    n = non_negative(text)
    if n > MAX_SAMPLES:
        raise argparse.ArgumentTypeError(f"{n} must be <= {MAX_SAMPLES} (1 + n <= 2**16 rows keep each sampled array "
                                         "int32-indexable and within ~1 GB)")
    return n
