"""Where a run's metrics rows go besides metrics.jsonl (the `log=` run setting).

    log=none          metrics.jsonl only (the default)
    log=tensorboard   also <run>/tb/: a TensorBoard event file (tensorboardX), one scalar per metric
                      of every row, at step = iteration (0-based); `tensorboard --logdir runs` shows
                      every run under a root, each named by its folder

The runner calls the sink once per row, saying whether that iteration's checkpoint was written. The
sink writes rows when their checkpoint is: the event file then holds exactly the rows a resumed run
keeps (rows after the last checkpoint are redone on resume, and are not written twice), and a fresh
run writes nothing before its first checkpoint has put its folder in place (it is staged in
<run>.partial until then). A run resumed with log=tensorboard whose folder has no tb/ yet (it ran
with log=none so far) first writes the rows it already has. TensorBoard therefore lags the progress
bar by up to checkpoint_every iterations.
"""
from __future__ import annotations

import math
import pathlib

SINKS = ("none", "tensorboard")
TB_FOLDER = "tb"


class NoSink:
    def __call__(self, row: dict, checkpointed: bool) -> None:
        pass

    def close(self) -> None:
        pass


class TensorBoardSink:
    """Every numeric field of each row (but iteration) as a scalar of that name at step = iteration,
    into <folder>/tb/ once the row's checkpoint is written (see the module docstring)."""

    def __init__(self, folder: pathlib.Path, rows_so_far: list[dict]):
        self.folder, self.pending, self.writer = pathlib.Path(folder), [], None
        if rows_so_far and not (self.folder / TB_FOLDER).exists():
            self.pending = list(rows_so_far)  # resumed from a run that logged no TensorBoard yet

    def __call__(self, row: dict, checkpointed: bool) -> None:
        self.pending.append(row)
        if checkpointed:
            self._write()

    def _write(self) -> None:
        if self.writer is None:
            import uuid

            from tensorboardX import SummaryWriter

            # its own file per writer (tensorboardX names files by the second: a resume within
            # the same second would overwrite the earlier one's)
            self.writer = SummaryWriter(logdir=str(self.folder / TB_FOLDER), flush_secs=3600, filename_suffix=f".{uuid.uuid4().hex[:8]}")
        for row in self.pending:
            step = int(row["iteration"])
            for key, value in row.items():
                if key != "iteration" and isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
                    self.writer.add_scalar(key, value, step)
        self.writer.flush()
        self.pending = []

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None
        self.pending = []  # rows after the last checkpoint: a resumed run redoes them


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
