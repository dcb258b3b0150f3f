"""The log=tensorboard sink (mjx_mips/experiment/sinks.py): the scalars it writes, read back from
the event file; rows written only once their checkpoint is; a resumed run's backfill; a real run."""
import json
import pathlib
import struct

import pytest

from mjx_mips.experiment.sinks import TB_FOLDER, TensorBoardSink, check_sink, open_sink
from mjx_mips.validation import ConfigError


def read_scalars(folder: pathlib.Path) -> dict:
    """{tag: {step: value}} of every event file under folder (TFRecord framing: length, its crc,
    the Event proto, its crc)."""
    from tensorboardX.proto import event_pb2

    out = {}
    for path in sorted(folder.glob("events.out.tfevents.*")):
        data = path.read_bytes()
        at = 0
        while at < len(data):
            (n,) = struct.unpack("<Q", data[at:at + 8])
            event = event_pb2.Event.FromString(data[at + 12:at + 12 + n])
            at += 12 + n + 4
            for v in event.summary.value:
                out.setdefault(v.tag, {})[event.step] = v.simple_value
    return out


def row(i, **extra):
    return {"iteration": i, "rollouts": 8 * (i + 1), "mean_reward": -1.0 / (i + 1), "n_diverged": 0,
            "run_id": "abc", "t_iter_ms": 2.5} | extra


def test_rows_are_written_when_their_checkpoint_is(tmp_path):
    sink = TensorBoardSink(tmp_path, [])
    sink(row(0), False)
    assert not (tmp_path / TB_FOLDER).exists()  # a fresh run writes nothing before its first checkpoint
    sink(row(1), True)
    sink(row(2), False)  # after the last checkpoint: a resumed run redoes it, so it is dropped
    sink.close()
    got = read_scalars(tmp_path / TB_FOLDER)
    assert set(got) == {"rollouts", "mean_reward", "n_diverged", "t_iter_ms"}  # numbers only, no iteration / run_id
    assert got["mean_reward"] == {0: -1.0, 1: -0.5}
    assert got["rollouts"] == {0: 8.0, 1: 16.0}


def test_a_resumed_run_without_tb_writes_its_earlier_rows_first(tmp_path):
    sink = TensorBoardSink(tmp_path, [row(0), row(1)])
    sink(row(2), True)
    sink.close()
    assert read_scalars(tmp_path / TB_FOLDER)["mean_reward"] == pytest.approx({0: -1.0, 1: -0.5, 2: -1 / 3})
    again = TensorBoardSink(tmp_path, [row(0), row(1), row(2)])  # tb/ exists: those rows are there already
    again(row(3), True)
    again.close()
    assert sorted(read_scalars(tmp_path / TB_FOLDER)["mean_reward"]) == [0, 1, 2, 3]


def test_rows_kept_by_a_resume_but_never_written_are_written_first(tmp_path):
    """A kill after checkpoint 4 was written but before the sink wrote rows 2-3 (the runner calls
    the sink after the checkpoint), or a stretch resumed with log=none: the resumed run keeps rows
    0-3, tb/ holds 0-1; the resumed sink writes 2-3 with its first checkpoint, and nothing twice."""
    sink = TensorBoardSink(tmp_path, [])
    sink(row(0), False)
    sink(row(1), True)
    sink(row(2), False)  # row 3 and its checkpoint: written to the run, then the kill
    resumed = TensorBoardSink(tmp_path, [row(0), row(1), row(2), row(3)])
    resumed(row(4), False)
    resumed(row(5), True)
    resumed.close()
    got = read_scalars(tmp_path / TB_FOLDER)["mean_reward"]
    assert got == pytest.approx({i: -1 / (i + 1) for i in range(6)})
    # no step twice: count the events per step across the event files
    from tensorboardX.proto import event_pb2

    steps = []
    for path in sorted((tmp_path / TB_FOLDER).glob("events.out.tfevents.*")):
        data, at = path.read_bytes(), 0
        while at < len(data):
            (n,) = struct.unpack("<Q", data[at:at + 8])
            event = event_pb2.Event.FromString(data[at + 12:at + 12 + n])
            at += 12 + n + 4
            steps += [event.step for v in event.summary.value if v.tag == "mean_reward"]
    assert sorted(steps) == list(range(6))


def test_non_finite_values_are_skipped_and_none_sink_writes_nothing(tmp_path):
    sink = TensorBoardSink(tmp_path / "a", [])
    sink(row(0, kl=float("nan")), True)
    sink.close()
    assert "kl" not in read_scalars(tmp_path / "a" / TB_FOLDER)
    none = open_sink("none", tmp_path / "b", [row(0)])
    none(row(1), True)
    none.close()
    assert not (tmp_path / "b").exists()


def test_bad_log_setting_is_one_line():
    assert check_sink("log", "tensorboard") == "tensorboard"
    with pytest.raises(ConfigError) as e:
        check_sink("log", "wandb")
    assert str(e.value) == "log='wandb': choose one of none, tensorboard"


def test_a_run_with_log_tensorboard(tmp_path):
    """sweeps/run.py log=tensorboard: tb/ beside metrics.jsonl holds every row's scalars; log does
    not change the run's identity (resuming with log=none is allowed)."""
    from mjx_mips.experiment import cli

    out = tmp_path / "runs"
    args = ["task=synthetic", "batch=16", "iterations=3", "checkpoint_every=2", "progress=false", f"out={out}"]
    assert cli.main(args + ["log=tensorboard"]) == 0
    folder = out / "synthetic" / "mi_em" / "seed0"
    rows = [json.loads(line) for line in (folder / "metrics.jsonl").read_text().splitlines()]
    got = read_scalars(folder / TB_FOLDER)
    assert len(rows) == 3
    for key in ("mean_reward", "mean_traj_reward", "sigma_trace", "t_iter_ms"):
        assert got[key] == pytest.approx({r["iteration"]: r[key] for r in rows}, rel=1e-6), key
    assert cli.main(args + ["log=none"]) == 0  # finished: skipped, not refused as another configuration
