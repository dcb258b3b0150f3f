"""Turn benchmark records (sweeps/bench.py's benchmarks.json) into results/benchmarks.md and a
log-log plot of MJX steps/s against K with the mujoco.rollout line.

    python sweeps/bench_report.py --json results/benchmarks.json --out results

Writes <out>/benchmarks.png and <out>/benchmarks.md, each renamed into place whole, and prints
the report. Exit status: 0 written, 2 bad input (--json missing or not a list of records, --extra
unreadable), 6 --out cannot be written (a file, not a folder; read-only), 130 interrupted (Ctrl-C
or SIGTERM, at any instant: one line). `read_records` and `add_records` are how sweeps/bench.py
and sweeps/bench_default_run.py read and extend benchmarks.json.
"""
from __future__ import annotations

import json
import pathlib

from mjx_mips.analysis.benchmarks import plot, report
from mjx_mips.commands.common import (BAD_INPUT, Parser, Refused, cannot_write, fail, in_path, one_line_refusals, out_path,
                                      read_input, refuse_inside_a_run)
from mjx_mips.experiment import interrupts


RECORD_KEYS = frozenset({"task", "K", "T", "impl", "device", "date", "command", "versions"})  # what every bench.py record has


def read_records(path: pathlib.Path) -> list[dict]:
    """The records of a benchmarks.json ([] where there is none yet). Raises Refused (one line,
    status 2) for a file that is not a regular one of at most MAX_INPUT_BYTES (`read_input`) or
    not a JSON list of records with RECORD_KEYS."""
    data = read_input(path) if path.exists() else b"[]"  # a regular file, bounded: a pipe or /dev/zero is one line
    try:
        recs = json.loads(data)
    except ValueError as e:  # UnicodeDecodeError and json's errors are ValueErrors
        raise Refused(f"{path} cannot be read as JSON records: {str(e).splitlines()[0] if str(e) else type(e).__name__}", BAD_INPUT) from None
    if not isinstance(recs, list):
        raise Refused(f"{path} is not a JSON list of records", BAD_INPUT)
    for i, rec in enumerate(recs):
        missing = sorted(RECORD_KEYS - set(rec)) if isinstance(rec, dict) else None
        if missing is None or missing:
            what = f"lacks {', '.join(missing)}" if missing else f"is {type(rec).__name__}, not a record"
            raise Refused(f"{path}: record {i} {what} (each record is an object with {', '.join(sorted(RECORD_KEYS))})", BAD_INPUT)
    return recs


def add_records(path: pathlib.Path, records: list[dict]) -> None:
    """benchmarks.json's records and then these, the file renamed into place whole (a kill leaves
    the old list or the new one), under <path>.lock: two writers at once (bench.py beside
    bench_default_run.py) each extend what the other wrote. Raises Refused (a file that is not a
    JSON list: 2), OSError."""
    from filelock import FileLock

    from mjx_mips.experiment.store import atomic_write

    with FileLock(str(path.with_name(path.name + ".lock"))):  # flock: a killed holder releases it
        atomic_write(path, (json.dumps(read_records(path) + records, indent=1) + "\n").encode())


@one_line_refusals
def main(argv=None) -> int:
    p = Parser(description=__doc__.splitlines()[0])
    p.add_argument("--json", type=in_path, default="results/benchmarks.json")
    p.add_argument("--out", type=out_path, default="results")
    p.add_argument("--extra", type=in_path, default=None, help="a Markdown file appended to the report")
    a = p.parse_args(argv)
    refuse_inside_a_run(a.out, a.out)
    path = pathlib.Path(a.json)
    if not path.exists():
        raise Refused(f"--json {path} does not exist")
    recs = read_records(path)
    extra = read_extra(a.extra)
    try:
        text = report(recs, extra)
    except KeyError as e:  # a record that has the keys of every record but not those of its impl
        return fail(Refused(f"{path}: a record lacks {e}, which its impl's table shows"))
    out = pathlib.Path(a.out)
    interrupts.check()  # a signal recorded during a lazy import: stop before writing anything
    try:
        out.mkdir(parents=True, exist_ok=True)
        plot(recs, out / "benchmarks.png")
        from mjx_mips.experiment.store import atomic_write

        atomic_write(out / "benchmarks.md", text.encode())
    except OSError as e:
        return fail(cannot_write(out, e, folder=True))
    print(text)
    return 0


def read_extra(extra: str | None) -> str:
    """--extra's Markdown ("" without one). Raises Refused (status 2)."""
    if not extra:
        return ""
    try:
        return read_input(extra, "--extra").decode("utf-8")
    except UnicodeDecodeError as e:
        raise Refused(f"--extra {extra}: {e}", BAD_INPUT) from None

