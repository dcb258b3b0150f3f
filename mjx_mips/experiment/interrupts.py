"""Ctrl-C and SIGTERM for the command line: one line and exit status 130 from the first instant.

`install()` (sweeps/run.py calls it before importing anything else) makes SIGINT and SIGTERM
raise KeyboardInterrupt, as Python's own SIGINT handler does, and also records them. An exception
cannot be delivered everywhere: raised during an import, the importing library often turns it
into an ImportError (numpy, jaxlib do), and raised inside a garbage-collector callback (JAX has
one) or a finaliser it is printed as "Exception ignored ..." and dropped. So the record counts,
not the exception: during an import the handler only records; `check()` raises KeyboardInterrupt
wherever the command can stop cleanly (after the imports, after validation, before each job and
each iteration); and the command line exits with 130 whenever `interrupted()`, whatever became
of the exception (any error after an interrupt counts as the interrupt). Dropped
KeyboardInterrupts are not printed (`sys.unraisablehook`), so the user sees one line. The
interrupted command then leaves through `leave()`, without Python's finalisation.

Standard library only: this module is imported before JAX, Hydra and the rest.
"""
from __future__ import annotations

import os
import signal
import sys
from typing import NoReturn

_received: list[int] = []  # the signals received, in order


def _importing(frame) -> bool:
    while frame is not None:
        if frame.f_code.co_filename.startswith("<frozen importlib"):
            return True
        frame = frame.f_back
    return False


def _handler(signum, frame) -> None:
    _received.append(signum)
    if not _importing(frame):  # during an import: raised by the next check(), after it
        raise KeyboardInterrupt


def _unraisable(hook):
    def quiet(unraisable) -> None:
        if isinstance(unraisable.exc_value, KeyboardInterrupt):
            return  # recorded by _handler; check() raises it again where it can be handled
        hook(unraisable)

    return quiet


def install() -> None:
    """SIGINT and SIGTERM raise KeyboardInterrupt and are recorded (main thread only)."""
    signal.signal(signal.SIGINT, _handler)
    signal.signal(signal.SIGTERM, _handler)
    if not getattr(sys.unraisablehook, "_mjx_mips_quiet", False):
        sys.unraisablehook = _unraisable(sys.unraisablehook)
        sys.unraisablehook._mjx_mips_quiet = True


def interrupted() -> bool:
    """Whether SIGINT or SIGTERM arrived since install()."""
    return bool(_received)


def check() -> None:
    """Raise KeyboardInterrupt if an interrupt arrived whose exception may have been dropped."""
    if _received:
        raise KeyboardInterrupt


def leave(status: int) -> NoReturn:
    """End the interrupted process with `status`: at once, skipping Python's finalisation (atexit
    handlers, object destructors, module teardown) after flushing stdout and stderr, unless the
    process holds multiprocessing state, which then exits the usual way.

    A KeyboardInterrupt raised at an arbitrary instant can leave a library half-way through
    something (JAX compiling its first operations, say), and finalising what it left can crash
    the process: SIGSEGV after the "interrupted" line, once on CI (SIGTERM 8 s into
    `python sweeps/run.py`) and once in 154 SIGTERMs sent 3-22 s in on a 2-core machine. Nothing an
    interrupted command holds needs finalising: run files are written atomically or appended and
    closed row by row, a sink is flushed with each checkpoint (rows after it are redone on
    resume), the run locks are released by the kernel, and the command removed its temporary
    folders on the way out.

    Multiprocessing state is the exception: the joblib launcher's parent holds its worker pool's
    named semaphores and child processes, which only Python's own exit hooks (multiprocessing's,
    loky's) release; skipped, the semaphores leak and loky's resource tracker warns about them on
    the user's terminal after the "interrupted" line (seen on CI). Such a parent runs no JAX
    computation itself (its jobs run in the workers). multiprocessing.util, imported by anything
    that makes a pool, queue, lock or child, is taken as the sign of such state: a single run, or
    a sweep run in process, does not import it (JAX 0.10); where some library imports it anyway,
    the process exits the usual way, as every interrupted process did before."""
    _exit_unfinalised(status)


def _exit_unfinalised(status: int) -> NoReturn:
    """os._exit(status) after flushing stdout and stderr; sys.exit(status) where the process holds
    multiprocessing state (`leave` says why)."""
    if "multiprocessing.util" in sys.modules:
        sys.exit(status)
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed or broken stream: nothing more can reach it
            pass
    os._exit(status)


def run_main(main, message: str = "interrupted") -> NoReturn:
    """sys.exit(main()) for a command that called install() first: a Ctrl-C or SIGTERM at any
    instant (its imports included: recorded there, noticed here) ends it with `message` on one
    line and status 130, any error after an interrupt counting as the interrupt. Warnings print
    as one line each; a reader that closes stdout early (`| head`) ends it quietly (141)."""
    import warnings

    warnings.formatwarning = _one_line_warning
    try:
        check()
        status = main()
    except SystemExit:
        raise
    except BrokenPipeError:  # stdout closed by its reader (`| head`): nothing more can reach it
        _quiet_stdout()
        sys.exit(141)  # what a process killed by SIGPIPE reports (128 + 13), as the shell's own tools do
    except BaseException as e:
        if not (isinstance(e, KeyboardInterrupt) or interrupted()):
            raise
        print(message, file=sys.stderr)
        leave(130)
    if interrupted():  # recorded during a lazy import, or reported by main itself (status 130)
        if status != 130:
            print(message, file=sys.stderr)
        leave(130)
    finish(status)


def _one_line_warning(message, category, filename, lineno, line=None) -> str:
    """A warning as the commands print it: "<Category>: <message>", one line (a skipped run folder
    is named in its message), without the source line Python's default format adds."""
    return f"{category.__name__}: {message}\n"


def finish(status: int, finalise: bool = True) -> NoReturn:
    """sys.exit(status) for a command whose work is done and written: SIGINT and SIGTERM are
    ignored from here on, through Python's exit. A handler of ours would no longer run there
    (finalisation restores the default disposition), so a signal in that window would kill the
    finished command without a word (status -15); ignored, it exits with its work's status.

    finalise=False skips Python's finalisation as `leave` does (multiprocessing state excepted),
    for sweeps/run.py after a success, whose files are all written and closed by then (each
    renamed into place whole, the metrics closed row by row, every sink closed with its run):
    JAX's and Python's teardown took 0.5-1.7 s of the main job on 2 CPU cores
    (bench_default_run's `exit`)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    if not finalise:
        _exit_unfinalised(status)
    sys.exit(status)


def _quiet_stdout() -> None:
    """stdout pointed at /dev/null, so that the interpreter's exit flush does not fail on the
    broken pipe again (Python's documented remedy for SIGPIPE)."""
    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except (OSError, ValueError):
        pass
