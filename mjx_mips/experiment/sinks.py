"""Where a run's metrics rows go besides metrics.jsonl (the `log=` run setting).

    log=none          metrics.jsonl only (the default)
    log=tensorboard   also <run>/tb/: TensorBoard event files (tensorboardX; one per checkpoint),
                      one scalar per metric of every row, at step = iteration (0-based);
                      `tensorboard --logdir runs` shows every run under a root, each named by its folder

The runner calls the sink once per row, after the row's checkpoint (if any) is written, saying
whether it was. The sink writes rows when their checkpoint is, then records in tb/written.json the
last iteration its event files hold: the event files then hold the rows a resumed run keeps (rows
after the last checkpoint are redone on resume, and are not written twice), and a fresh run writes
nothing before its first checkpoint has put its folder in place (it is staged in <run>.partial
until then). A resumed run first writes the rows it keeps beyond that record: those of a kill
between a checkpoint and the sink's write, or of a stretch run with log=none. Only a kill between
an event file's flush and the record's update writes rows twice, with identical values (a resumed
run repeats the interrupted one bitwise). TensorBoard lags the progress bar by up to
checkpoint_every iterations.
"""
from __future__ import annotations

import json
import math
import pathlib

from mjx_mips.experiment.files import atomic_write, read_regular

SINKS = ("none", "tensorboard")
TB_FOLDER = "tb"
WRITTEN = "written.json"  # in tb/: {"through": the last iteration the event files hold}


class NoSink:
    def __call__(self, row: dict, checkpointed: bool) -> None:
        pass

    def close(self) -> None:
        pass


class TensorBoardSink:
    """Every numeric field of each row (but iteration) as a scalar of that name at step = iteration,
    into <folder>/tb/ once the row's checkpoint is written (see the module docstring)."""

    def __init__(self, folder: pathlib.Path, rows_so_far: list[dict]):
        self.folder = pathlib.Path(folder)
        through = written_through(self.folder / TB_FOLDER)
        self.pending = [r for r in rows_so_far if int(r["iteration"]) > through]  # kept rows not in tb/ yet

    def __call__(self, row: dict, checkpointed: bool) -> None:
        self.pending.append(row)
        if checkpointed:
            self._write()

    def _write(self) -> None:
        """The pending rows into a new event file, closed before the record says they are there.
        SummaryWriter.flush does not wait for the writer's queue (its thread may not have written
        the events yet: a kill then loses rows the record counts), close does."""
        import uuid

        from tensorboardX import SummaryWriter

        if not self.pending:
            return
        # its own file per write (tensorboardX names files by the second: a later writer within
        # the same second would overwrite the earlier one's)
        writer = SummaryWriter(logdir=str(self.folder / TB_FOLDER), flush_secs=3600, filename_suffix=f".{uuid.uuid4().hex[:8]}")
        try:
            for row in self.pending:
                step = int(row["iteration"])
                for key, value in row.items():
                    if key != "iteration" and isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
                        writer.add_scalar(key, value, step)
        finally:
            writer.close()
        through = {"through": int(self.pending[-1]["iteration"])}
        atomic_write(self.folder / TB_FOLDER / WRITTEN, (json.dumps(through) + "\n").encode())
        self.pending = []

    def close(self) -> None:
        self.pending = []  # rows after the last checkpoint: a resumed run redoes them


def written_through(tb: pathlib.Path) -> int:
    """The last iteration the event files under tb/ hold, by its record; -1 without one (no tb/,
    a tb/ of a writer killed before its first record, or a damaged record): the kept rows are then
    written again, identical to what may be there, rather than lost."""
    try:
        through = json.loads(read_regular(tb / WRITTEN, 2**16))["through"]
    except (OSError, ValueError, KeyError, TypeError):
        return -1
    return through if isinstance(through, int) and not isinstance(through, bool) else -1


def check_sink(name: str, value) -> str:
    """The `log` setting's check: a known sink whose library is installed. Raises ConfigError."""
    from mjx_mips.validation import ConfigError

    if value not in SINKS:
        raise ConfigError(name, value, f"choose one of {', '.join(SINKS)}")
    if value == "tensorboard":
        try:
            import tensorboardX  # noqa: F401
        except ImportError:
            raise ConfigError(name, value, "needs tensorboardX (pip install tensorboardX; brax installs it)") from None
    return value


def open_sink(kind: str, folder: pathlib.Path, rows_so_far: list[dict]):
    """The sink of the `log` setting for one run folder."""
    return TensorBoardSink(folder, rows_so_far) if kind == "tensorboard" else NoSink()
