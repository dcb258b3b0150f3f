"""Where a run's process is, for measuring its start-up (sweeps/bench_default_run.py).

    MJX_MIPS_TIMELINE=/tmp/t.txt python sweeps/run.py ...   # the runner marks its phases there
    mark("compile")                                          # one line "compile <seconds>", appended
    read("/tmp/t.txt")                                       # -> [("compile", 1234.5), ...]

With $MJX_MIPS_TIMELINE naming a file, `mark(event)` appends one line "<event> <seconds>" to it;
without it, nothing happens. The seconds are the system's monotonic clock (CLOCK_MONOTONIC),
which every process of a machine shares, so the process that started this one places each event
after its own start (`now()` there too). The runner's events, in order: "cli" (the command line
entered, Python's start and the command's imports behind it), "compile" (settings checked, the
model on the device, the state made: the phases' first calls begin), "iterate" (compiled: the
loop begins), "iterated" (the loop's last iteration done), "written" (the final evaluation and
every run folder's summary written). A multirun repeats them per job.
"""
from __future__ import annotations

import os
import time

ENV = "MJX_MIPS_TIMELINE"
EVENTS = ("cli", "compile", "iterate", "iterated", "written")


def now() -> float:
    """Seconds of the system's monotonic clock, the same in every process of this machine."""
    return time.clock_gettime(time.CLOCK_MONOTONIC)


def mark(event: str) -> None:
    """Append "<event> <now()>" to the file $MJX_MIPS_TIMELINE names; nothing without it."""
    path = os.environ.get(ENV)
    if path:
        with open(path, "a") as f:
            f.write(f"{event} {now():.6f}\n")


def read(path) -> list[tuple[str, float]]:
    """The (event, seconds) lines of a timeline file, in the order they were marked ([] if there is none)."""
    try:
        with open(path) as f:
            lines = f.read().splitlines()
    except FileNotFoundError:
        return []
    out = []
    for line in lines:
        event, _, t = line.partition(" ")
        out.append((event, float(t)))
    return out
