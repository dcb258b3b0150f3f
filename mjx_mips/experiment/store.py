"""A run's folder on disk: every file of it, their checks, and the lock that keeps two runs out of it.

    <out>/<task>/<label>/seed<k>/        the run
        config.yaml      the resolved configuration and the run's id (written with the first checkpoint)
        metrics.jsonl    one JSON line per iteration, rows 0, 1, 2, ... in order, each with the run's id
        checkpoint.npz   the search state by name, its iteration, configuration, run id and digest
        checkpoints/it<iteration>.npz  with keep_checkpoints=true: every checkpoint, kept (same format)
        summary.json     written last: its presence marks a finished run (a digest of all it holds
                         and of the final checkpoint's, so that no value of it is edited unseen)
    <out>/<task>/<label>/seed<k>.lock    held (flock, via filelock) by the process writing the run
    <out>/<task>/<label>/seed<k>.owner   who holds it: pid, host, start time
    <out>/<task>/<label>/seed<k>.partial a fresh run until its first checkpoint
    <out>/<task>/<label>/seed<k>.old     the run an overwrite=true replaces, while it is swapped out

`RunFolder` is the only writer of these files. Every file is replaced atomically (temp file +
fsync + rename; the temp file is removed if the write fails, and by the next holder of the lock if
the process was killed), so a run killed at any instant leaves the old or the new version, never a
torn one, except for the last line of metrics.jsonl, which is appended and may be torn: it is
dropped.

A fresh run (a new one, or overwrite=true of an old one) is written into seed<k>.partial and
moved into place at its first checkpoint (seed<k>.partial gets its config.yaml, then seed<k> ->
seed<k>.old, seed<k>.partial -> seed<k>, then seed<k>.old deleted), so a run that fails before it
has anything to keep leaves an existing run as it was. A kill (or Ctrl-C) at any step of that swap
is repaired by the next process that looks at the folder, under the lock (`_repair`): a staging
folder that holds its config.yaml is swapped in (the new run had written its first checkpoint, the
point from which overwrite=true replaces the old one), any other staging folder is deleted (a
fresh run before its first checkpoint keeps nothing), a swapped-out seed<k>.old is deleted once
the new run is in place and moved back otherwise. The folder then holds the old run or the new
one, never neither, and nothing is left beside it.

What identifies a run is its id (made when it starts fresh) and its configuration: every metrics
row, the checkpoint and the summary carry the id, the checkpoint its configuration, a digest of
the metrics rows before it (the summary: of all of them) and a digest of all it holds, and both
resumed and finished runs are checked against them. `read_run` makes the same checks without the
lock and writing nothing (`check_checkpoint`, `check_rows`, `check_finished`, shared with
`RunFolder`): every loader of run folders reads through it. Anything found
damaged or inconsistent (a file that does not parse, metrics rows that do not cover the iterations
before the checkpoint or belong to another run, a checkpoint of another configuration, a folder
with files but no configuration) raises `Damaged` and deletes nothing; overwrite=true starts the
run again.

Checkpoints of format 1 (arrays leaf0, leaf1, ... in the state's tree order, no run id or digest),
as older runs wrote them, still load.

The store is five modules, each of one concern, importing down this list only; this one gathers
their public names (every `from mjx_mips.experiment.store import ...` keeps working):

    files.py       atomic_write, read_regular: a file written whole, a file read only if regular and bounded
    errors.py      RunError, Busy, Damaged, Unwritable, NotARun (their exit statuses); `damaged`, the one line
    checkpoint.py  the checkpoint file: write, read and verify, restore into a state
    checks.py      the layout (seed<k>, staging), metrics rows parsed, the checks, `read_run`, `experiment_of`
    folder.py      RunFolder: the one writer, its lock, staging and swap, resume and finish

A root packed into one archive (python sweeps/pack.py) is read by `read_run` where its folder
was, with the same checks and refusals: packed.py, which checks.py reads through.
"""
from __future__ import annotations

import io
import os  # noqa: F401 (store.os: the module atomic_write renames with, as tests patch it)
import pathlib

from mjx_mips.experiment.checkpoint import (CHECKPOINT_FORMAT, KEPT_CHECKPOINTS, Checkpoint, checkpoint_bytes, checkpoint_file,
                                            kept_checkpoint_name, read_checkpoint, restore_state, state_arrays)
from mjx_mips.experiment.checks import (RUN_FILES, SEED_FOLDER, STAGING_SUFFIXES, RunFiles, check_checkpoint, check_finished,
                                        check_rows, check_rows_within, check_settings, check_summary, check_summary_final,
                                        differences, enclosing_run, experiment_of, is_run_folder, parse_metrics, read_run,
                                        rows_digest, run_identity, summary_digest)
from mjx_mips.experiment.errors import Busy, Damaged, NotARun, RunError, Unwritable
from mjx_mips.experiment.files import MAX_FILE_BYTES, atomic_write, check_replaceable, read_regular, remove_stale_temporaries
from mjx_mips.experiment.folder import RunFolder

__all__ = [
    "CHECKPOINT_FORMAT", "KEPT_CHECKPOINTS", "Checkpoint", "checkpoint_bytes", "checkpoint_file", "kept_checkpoint_name",
    "read_checkpoint", "restore_state", "state_arrays",
    "RUN_FILES", "SEED_FOLDER", "STAGING_SUFFIXES", "RunFiles", "check_checkpoint", "check_finished", "check_rows",
    "check_rows_within", "check_settings", "check_summary", "check_summary_final", "differences", "enclosing_run",
    "experiment_of", "is_run_folder", "parse_metrics", "read_run", "rows_digest", "run_identity", "summary_digest",
    "Busy", "Damaged", "NotARun", "RunError", "Unwritable",
    "MAX_FILE_BYTES", "atomic_write", "atomic_savefig", "check_replaceable", "read_regular", "remove_stale_temporaries",
    "RunFolder",
]


def atomic_savefig(fig, path, dpi: int = 110) -> None:
    """A matplotlib figure as a PNG at path, renamed into place whole (atomic_write).

    Defined here, not in files.py: it calls this module's `atomic_write`, the name a test harness
    replaces (tests/_kill_at_write.py) to kill a command at its Nth write, PNGs counted."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    atomic_write(pathlib.Path(path), buf.getvalue())
