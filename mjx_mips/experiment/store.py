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
"""
from __future__ import annotations

import errno
import glob
import hashlib
import io
import json
import math
import os
import pathlib
import re
import shutil
import socket
import stat
import time
import uuid
import zipfile
from typing import Any, NamedTuple

import numpy as np
import yaml

from mjx_mips.experiment.config import Experiment, identity_of

RUN_FILES = ("config.yaml", "metrics.jsonl", "checkpoint.npz", "summary.json")  # what a run folder holds
KEPT_CHECKPOINTS = "checkpoints"  # keep_checkpoints=true: <run>/checkpoints/it<iteration>.npz


def kept_checkpoint_name(iteration: int) -> str:
    """The file name of the checkpoint kept after `iteration` iterations (zero-padded: sorts by iteration)."""
    return f"it{iteration:05d}.npz"


CHECKPOINT_FORMAT = 3  # 3: format 2 + the digest of the metrics rows before it; 2: arrays by name
                       # ("state.promp.mu_w"), run id, digest; 1: leaf0, leaf1, ...
_TEMP = re.compile(r"^\..+\.tmp\d+$")  # what atomic_write leaves behind when killed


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


def _damaged(path: pathlib.Path, why: str) -> Damaged:
    return Damaged(f"{path} {why}; overwrite=true starts this run again")


def _why(e: BaseException) -> str:
    first = str(e).splitlines()[0] if str(e) else ""
    return f"is damaged ({type(e).__name__}: {first})" if first else f"is damaged ({type(e).__name__})"


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, another user's
        return True
    return True


def remove_stale_temporaries(path: pathlib.Path) -> None:
    """Delete the temporary files atomic_write left beside path when a process was killed before
    its rename (.<name>.tmp<pid> of a pid no longer alive); a live writer's is left alone."""
    for old in path.parent.glob(f".{glob.escape(path.name)}.tmp*"):
        pid = old.name.rsplit(".tmp", 1)[-1]
        if pid.isdigit() and int(pid) != os.getpid() and not _pid_alive(int(pid)):
            old.unlink(missing_ok=True)


# The largest file read from a run folder: metrics.jsonl of about a million iterations, a
# checkpoint of a ProMP of 10000 weights. Larger is no run's file, and reading it whole (as every
# reader here does) could take the memory.
MAX_FILE_BYTES = 2**30


def read_regular(path, limit: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of path (links followed), a regular file of at most `limit` bytes. Raises
    OSError (its message one line) for anything else: a named pipe would block the read until
    some process wrote to it, a device such as /dev/zero would be read until memory ran out.
    Opened without blocking, so a pipe is refused at once."""
    too_big = OSError(f"larger than {limit} bytes, more than a file of its kind holds")
    with open(os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC), "rb") as f:  # closes the descriptor
        st = os.fstat(f.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise OSError("not a regular file (a pipe, device or socket is never read)")
        if st.st_size > limit:
            raise too_big
        data = f.read(limit + 1)  # one more: a file that grew since
    if len(data) > limit:
        raise too_big
    return data


def check_replaceable(path: pathlib.Path) -> None:
    """Raise OSError where path names a device, a pipe or a socket, which a rename into place
    would replace (a folder is left to rename's own error)."""
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return
    if not (stat.S_ISREG(mode) or stat.S_ISLNK(mode) or stat.S_ISDIR(mode)):
        raise OSError(errno.EEXIST, f"{path} is not a regular file (a device, pipe or socket is never replaced)")


def atomic_write(path: pathlib.Path, data: bytes) -> None:
    """Write data to path so that readers see the old or the new file, never a partial one (a
    temporary file in the same folder, fsync, rename); what a killed earlier write left is removed.
    A path that is a device, a pipe or a socket is refused (OSError), not renamed over: `--out
    /dev/full` must not replace the device node."""
    check_replaceable(path)
    if path.parent.is_dir():
        remove_stale_temporaries(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_savefig(fig, path, dpi: int = 110) -> None:
    """A matplotlib figure as a PNG at path, renamed into place whole (atomic_write)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    atomic_write(pathlib.Path(path), buf.getvalue())


def _flat(d: dict, prefix: str = "") -> dict:
    """{"method": {"epsilon": 1}} -> {"method.epsilon": 1}, for naming the values that differ."""
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out |= _flat(v, f"{prefix}{k}.")
        else:
            out[prefix + k] = v
    return out


def differences(saved: dict, mine: dict) -> list[str]:
    """"key=old->new" for every value that differs between two identities."""
    before, after = _flat(saved), _flat(mine)
    return [f"{k}={before.get(k)!r}->{after.get(k)!r}" for k in sorted(set(before) | set(after)) if before.get(k) != after.get(k)]


# --------------------------------------------------------------------------- files, as data


class Checkpoint(NamedTuple):
    """A checkpoint file's contents. arrays: name -> array (formats 2, 3) or "leaf<i>" -> array
    (format 1); run_id None for format 1, identity None for a format-1 file stripped of its
    configuration (as the checkpoints kept in results/ are); rows_digest (format 3) the
    `rows_digest` of the metrics rows of the iterations before it, None before format 3; digest
    the digest of all it holds (None for format 1), which a finished run's summary names."""

    format: int
    iteration: int
    identity: dict | None
    run_id: str | None
    arrays: dict
    rows_digest: str | None = None
    digest: str | None = None


def _row_bytes(row: dict) -> bytes:
    """A metrics row in one canonical spelling (its JSON, keys sorted): a row and the same row
    parsed back from metrics.jsonl spell the same (Python's floats print as they parse)."""
    return (json.dumps(row, sort_keys=True) + "\n").encode()


def rows_digest(rows: list[dict]) -> str:
    """sha256 of metrics rows (in `_row_bytes`): what a checkpoint holds of the rows before it,
    so that a row edited after it was written is caught."""
    h = hashlib.sha256()
    for row in rows:
        h.update(_row_bytes(row))
    return h.hexdigest()


def state_arrays(state) -> dict[str, np.ndarray]:
    """The arrays of a state pytree by name: "state" + the leaf's path ("state.promp.mu_w")."""
    import jax

    return {"state" + jax.tree_util.keystr(p): np.asarray(x) for p, x in jax.tree_util.tree_flatten_with_path(state)[0]}


def _digest(fmt: int, iteration: int, identity_json: str, run_id: str, arrays: dict[str, np.ndarray],
            rows: str = "") -> str:
    """sha256 of everything a checkpoint holds: an edit of any part of it is caught on loading."""
    head = f"{fmt}|{iteration}|{identity_json}|{run_id}" + (f"|{rows}" if fmt >= 3 else "")
    h = hashlib.sha256(head.encode())
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"|{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def checkpoint_bytes(state, iteration: int, identity: dict, run_id: str | None, rows: str) -> bytes:
    """The checkpoint file of a state (a pytree of host or device arrays) at `iteration`; rows:
    the `rows_digest` of the metrics rows of iterations 0 .. iteration - 1. run_id None (a run
    begun before run ids, resumed) is stored as ""."""
    return checkpoint_file(state, iteration, identity, run_id, rows)[0]


def checkpoint_file(state, iteration: int, identity: dict, run_id: str | None, rows: str) -> tuple[bytes, str]:
    """checkpoint_bytes and the digest the file holds. -> (bytes, digest)."""
    run_id = run_id or ""
    arrays = state_arrays(state)
    identity_json = json.dumps(identity, sort_keys=True)
    digest = _digest(CHECKPOINT_FORMAT, iteration, identity_json, run_id, arrays, rows)
    buf = io.BytesIO()
    np.savez(buf, format=np.asarray(CHECKPOINT_FORMAT), iteration=np.asarray(iteration), config=np.asarray(identity_json),
             run_id=np.asarray(run_id), rows_digest=np.asarray(rows), digest=np.asarray(digest), **arrays)
    return buf.getvalue(), digest


def read_checkpoint(path: pathlib.Path) -> Checkpoint:
    """Parse and verify a checkpoint file (either format). Raises Damaged."""
    try:
        with np.load(io.BytesIO(read_regular(path)), allow_pickle=False) as z:
            files = dict(z.items())
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as e:
        raise _damaged(path, _why(e)) from None
    try:
        fmt = int(files.pop("format")) if "format" in files else 1
        it = files.pop("iteration")
        identity_json = str(files.pop("config")) if fmt > 1 or "config" in files else "null"
        identity = json.loads(identity_json)
        if it.shape != () or not np.issubdtype(it.dtype, np.integer) or int(it) < 0:
            raise ValueError("its iteration is not a non-negative integer")
        if not (isinstance(identity, dict) or (fmt == 1 and identity is None)):
            raise ValueError("its configuration is not a mapping")
        iteration = int(it)
        if fmt == 1:
            return Checkpoint(1, iteration, identity, None, files)
        if fmt not in (2, CHECKPOINT_FORMAT):
            raise ValueError(f"format {fmt}, this version reads 1 to {CHECKPOINT_FORMAT}")
        run_id, digest = str(files.pop("run_id")), str(files.pop("digest"))
        rows = str(files.pop("rows_digest")) if fmt >= 3 else ""
    except (KeyError, ValueError, TypeError) as e:
        raise _damaged(path, _why(e)) from None
    if _digest(fmt, iteration, identity_json, run_id, files, rows) != digest:
        raise _damaged(path, "is damaged (its digest does not match its contents)")
    return Checkpoint(fmt, iteration, identity, run_id or None, files, rows or None, digest)


def restore_state(ckpt: Checkpoint, like_state, path: pathlib.Path):
    """The checkpoint's state in the structure, shapes and dtypes of like_state. Raises Damaged."""
    import jax

    leaves, treedef = jax.tree.flatten(like_state)
    if ckpt.format == 1:
        names = [f"leaf{i}" for i in range(len(leaves))]
    else:
        names = list(state_arrays(like_state))
    if set(names) - set(ckpt.arrays) or (ckpt.format > 1 and set(ckpt.arrays) - set(names)):
        raise _damaged(path, "holds other arrays than this configuration's state")
    saved = [ckpt.arrays[n] for n in names]
    if any(np.shape(new) != np.shape(old) for new, old in zip(saved, leaves)):
        raise _damaged(path, "holds arrays of other shapes than this configuration's")
    restored = [jax.numpy.asarray(x, dtype=np.asarray(old).dtype) for x, old in zip(saved, leaves)]
    return jax.tree.unflatten(treedef, restored)


def parse_metrics(path: pathlib.Path, run_id: str | None, torn_tail_ok: bool = True) -> list[dict]:
    """Every row of metrics.jsonl, checked: each complete line is a JSON object, the rows are the
    iterations 0, 1, 2, ... in order, and each carries `run_id` (format-1 runs: none). A last line
    without its newline (torn by a kill) is dropped if torn_tail_ok, else refused. Raises Damaged."""
    try:
        text = read_regular(path).decode("utf-8") if path.exists() else ""
    except (OSError, UnicodeDecodeError) as e:
        raise _damaged(path, _why(e)) from None
    lines = text.split("\n")
    if lines[-1] and not torn_tail_ok:
        raise _damaged(path, f"line {len(lines)} is torn (no newline)")
    rows = []
    for n, line in enumerate(lines[:-1], 1):  # the part after the last newline is empty or torn
        try:
            row = json.loads(line)
        except ValueError:
            row = None
        if not (isinstance(row, dict) and row.get("iteration") == len(rows)):
            raise _damaged(path, f"line {n} is not the row of iteration {len(rows)}")
        if row.get("run_id") != run_id:
            raise _damaged(path, f"line {n} belongs to another run (run_id {row.get('run_id')!r}, the folder's is {run_id!r})")
        rows.append(row)
    return rows


def _read_parsed(path: pathlib.Path, parse):
    """parse(path's bytes). Raises Damaged naming the file where it cannot be read or parsed."""
    try:
        return parse(read_regular(path))
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, yaml.YAMLError, UnicodeDecodeError) as e:
        raise _damaged(path, _why(e)) from None


def _parse_yaml_mapping(data: bytes) -> dict:
    config = yaml.safe_load(data.decode("utf-8"))
    if not isinstance(config, dict):
        raise ValueError("not a mapping")
    return config


def _parse_summary(data: bytes) -> dict:
    summary = json.loads(data.decode("utf-8"))
    if not isinstance(summary, dict) or not isinstance(summary.get("final"), dict):
        raise ValueError("no final metrics")
    return summary


# --------------------------------------------------------------------------- the checks

SEED_FOLDER = re.compile(r"^seed(\d+)$")  # a run's folder name
STAGING_SUFFIXES = (".partial", ".old")  # seed<k>.partial: a fresh run before its first checkpoint; .old: swapped out


def is_run_folder(path: pathlib.Path) -> bool:
    """A run's folder (or its staging or swapped-out folder): seed<k> holding a run's file."""
    name = next((path.name.removesuffix(x) for x in STAGING_SUFFIXES if path.name.endswith(x)), path.name)
    return bool(SEED_FOLDER.match(name)) and path.is_dir() and any((path / f).exists() for f in RUN_FILES)


def enclosing_run(path) -> pathlib.Path | None:
    """The run folder that path is or lies inside (its kept checkpoints' folder too), links
    followed, or None: where a file written would be among a run's own."""
    real = pathlib.Path(os.path.realpath(os.path.abspath(path)))
    return next((folder for folder in (real, *real.parents) if is_run_folder(folder)), None)


class NotARun(RunError):
    """A folder that is not a run folder, or lacks what was asked of it; the message names it."""

    exit_status = 2


def check_checkpoint(ckpt: Checkpoint, config: dict, path: pathlib.Path, need_identity: bool = True) -> Checkpoint:
    """The checkpoint against its folder's config.yaml: written by this configuration (a
    config.yaml edited since, or one of another run, differs from what the checkpoint digested)
    and this run (run id), at an iteration in 1..iterations. need_identity=False accepts a
    format-1 file without a configuration (the runs committed in results/), which the runner
    does not resume. Raises Damaged."""
    saved = identity_of(config)
    if ckpt.identity is None and need_identity:
        raise _damaged(path, "holds no configuration to check it against")
    if ckpt.identity is not None and ckpt.identity != saved:
        raise _damaged(path, f"was written by another configuration ({', '.join(differences(ckpt.identity, saved))}; "
                       "config.yaml, written with it, says otherwise: one of the two was edited or replaced)")
    if ckpt.run_id != config.get("run_id"):
        raise _damaged(path, f"belongs to another run (run_id {ckpt.run_id!r}, config.yaml's {config.get('run_id')!r})")
    total = config.get("iterations")
    if not (isinstance(total, int) and 0 < ckpt.iteration <= total):
        raise _damaged(path, f"is at iteration {ckpt.iteration}, outside 1..{total}")
    return ckpt


def check_rows(rows: list[dict], ckpt: Checkpoint, path: pathlib.Path) -> list[dict]:
    """metrics.jsonl's rows against the checkpoint: they cover every iteration before it, and
    (format 3) those rows are the ones it was written after, unedited. Raises Damaged."""
    if len(rows) < ckpt.iteration:
        raise _damaged(path, f"covers iterations 0..{len(rows) - 1} but the checkpoint is at iteration {ckpt.iteration}")
    if ckpt.rows_digest is not None and rows_digest(rows[: ckpt.iteration]) != ckpt.rows_digest:
        raise _damaged(path, f"rows 0..{ckpt.iteration - 1} are not those the checkpoint was written after (edited?)")
    return rows


def check_finished(folder: pathlib.Path, config: dict, summary: dict, ckpt: Checkpoint | None, rows: list[dict]) -> None:
    """A finished run is whole: its summary of this run, its checkpoint at the last iteration and
    exactly one row per iteration, those the summary was written after (summaries with a
    rows_digest), the summary's final values those of the last row (`check_summary_final`) and
    the summary whole, written after this checkpoint (`check_summary`): checks the runner's skip
    of a finished run makes too. ckpt None: a finished run whose
    checkpoint was removed (most runs committed in results/ keep only their rows), which a reader
    accepts and the runner does not. Raises Damaged."""
    n = config.get("iterations")
    if summary.get("run_id") != config.get("run_id"):
        raise _damaged(folder / "summary.json", f"belongs to another run (run_id {summary.get('run_id')!r}, "
                       f"config.yaml's {config.get('run_id')!r})")
    if ckpt is not None and ckpt.iteration != n:
        raise _damaged(folder / "checkpoint.npz", f"is at iteration {ckpt.iteration}, not at the last one ({n}) of a finished run")
    if len(rows) != n:
        raise _damaged(folder / "metrics.jsonl", f"holds {len(rows)} rows for the {n} iterations of a finished run")
    if ckpt is not None:
        check_rows(rows, ckpt, folder / "metrics.jsonl")
    if "rows_digest" in summary and rows_digest(rows) != summary["rows_digest"]:
        raise _damaged(folder / "metrics.jsonl", "holds other rows than those its summary.json was written after (edited?)")
    check_summary_final(summary, rows, folder / "summary.json")  # first: it names the value edited
    check_summary(summary, ckpt, folder / "summary.json")


def summary_digest(summary: dict) -> str:
    """sha256 of a summary's every value but its `digest` (its JSON, keys sorted: a summary and the
    same one parsed back from summary.json spell the same), so that an edit of any of them, the
    final distribution's evaluation included, is caught as the rows' and the checkpoint's are."""
    rest = {k: v for k, v in summary.items() if k != "digest"}
    return hashlib.sha256(json.dumps(rest, sort_keys=True).encode()).hexdigest()


def check_summary(summary: dict, ckpt: Checkpoint | None, path: pathlib.Path) -> None:
    """summary.json whole (summaries written since they carry a digest): its digest holds (no
    value of it edited: the final distribution's evaluation, which no row holds, included), and it
    was written after this final checkpoint (`checkpoint_digest`, where the checkpoint is there).
    Summaries without a digest (older runs, those committed in results/) are accepted. Raises
    Damaged."""
    if "digest" in summary and summary_digest(summary) != summary["digest"]:
        raise _damaged(path, "is damaged (its digest does not match its contents: edited?)")
    said = summary.get("checkpoint_digest")
    if said is not None and ckpt is not None and ckpt.digest is not None and said != ckpt.digest:
        raise _damaged(path, "was written after another checkpoint than checkpoint.npz (replaced?)")


def _same_value(a: Any, b: Any) -> bool:
    """a == b, NaN equal to NaN: JSON spells a float as it parses back, so a value copied from
    one file to another is equal exactly, NaN included."""
    a_nan, b_nan = (isinstance(x, float) and math.isnan(x) for x in (a, b))
    return a_nan and b_nan if a_nan or b_nan else a == b


def check_summary_final(summary: dict, rows: list[dict], path: pathlib.Path) -> None:
    """summary.json's `final` holds the last metrics row's values (the runner copies them, its
    timings and run id left out), each exactly: the digests cover the rows, not the summary, so an
    edited final value (or NaN where the row is finite) would otherwise be read as the run's result.
    Raises Damaged naming the first value that differs."""
    last = rows[-1] if rows else {}
    for key, value in summary["final"].items():
        if key not in last:
            raise _damaged(path, f"is damaged (its final {key}={value!r} is no value of the last metrics row)")
        if not _same_value(value, last[key]):
            raise _damaged(path, f"is damaged (its final {key}={value!r} is not the last metrics row's {last[key]!r}: edited?)")


def check_rows_within(rows: list[dict], config: dict, path: pathlib.Path) -> None:
    """No metrics row of an iteration at or past config.yaml's `iterations`: the runner writes
    rows 0 .. iterations - 1 only, so one more is made up or appended (rows in order without
    duplicates are `parse_metrics`' check). A config.yaml without `iterations` (hand-written
    fixtures) has nothing to check against. Raises Damaged."""
    total = config.get("iterations")
    if isinstance(total, (int, float)) and not isinstance(total, bool) and len(rows) > total:
        raise _damaged(path, f"holds a row of iteration {len(rows) - 1}, past the {total} iterations of its configuration")


def _experiment(config: dict, path: pathlib.Path) -> Experiment:
    """experiment_from_saved(config); what it refuses (a ConfigError, or the TypeError of a value
    it cannot even compare, such as a method name that is a list) raised as Damaged, one line."""
    from mjx_mips.experiment.config import experiment_from_saved
    from mjx_mips.validation import ConfigError

    try:
        return experiment_from_saved(config)
    except ConfigError as e:
        raise Damaged(f"{path} holds a setting this version does not accept: {e}") from None
    except (TypeError, ValueError, KeyError, AttributeError) as e:
        raise _damaged(path, _why(e)) from None


def check_settings(config: dict, path: pathlib.Path) -> None:
    """Every setting of config.yaml is one this version has, of an allowed type and value, as
    `experiment_of` (load_run) builds the run's Experiment: so a loader of rows alone (load_runs)
    refuses what load_run refuses, and a value like `chunk: abc` or `log: [1]` never reaches a
    table as data. A task or method name (a string) this version does not register is not refused
    here: a table needs the names, not their code (load_run, which needs the code, refuses it);
    the other settings are checked with the default task and method in their place (an unknown
    method's own settings then go unchecked). Raises Damaged."""
    from mjx_mips.experiment.config import DEFAULT_METHOD, RunSettings
    from mjx_mips.methods import method_names
    from mjx_mips.tasks import task_names

    probe = dict(config)
    if isinstance(probe.get("task"), str) and probe["task"] not in task_names():
        probe["task"] = RunSettings.task
    method = probe.get("method")
    if isinstance(method, dict) and isinstance(method.get("name"), str) and method["name"] not in method_names():
        probe["method"] = {"name": DEFAULT_METHOD}
    _experiment(probe, path)


def run_identity(config: dict, folder: pathlib.Path, in_place: bool = True) -> dict:
    """{task, label, seed} as the run's config.yaml says (the label: its `label`, else the
    folder's, which the runner named from the method and its variant). in_place: the folder must
    be <task>/<label>/seed<k> of its own configuration, else Damaged (copied or renamed into
    another's place, where a table of runs would count it as that run)."""
    here = {"task": folder.parent.parent.name, "label": folder.parent.name, "seed": folder.name[len("seed"):]}
    said = {"task": config.get("task"), "label": config.get("label") or here["label"], "seed": config.get("seed", 0)}
    wrong = [k for k in ("task", "label", "seed") if str(said[k]) != here[k]]
    if wrong and in_place:
        name = f"{said['task']}/{said['label']}/seed{said['seed']}"
        raise Damaged(f"{folder}: its config.yaml is the run {name} (its {' and '.join(wrong)} not the folder's: "
                      "copied or renamed)")
    return {"task": said["task"], "label": said["label"], "seed": int(said["seed"])}


class RunFiles(NamedTuple):
    """A run folder's files, read and checked against each other (`read_run`).

    folder: its path. config: config.yaml as written. identity: task, label, seed (config.yaml's).
    rows: metrics.jsonl's rows (an unfinished run's torn last line dropped). checkpoint: None
    before the first (and in a finished run whose checkpoint was removed). summary:
    summary.json, None while unfinished."""

    folder: pathlib.Path
    config: dict
    identity: dict
    rows: list[dict]
    checkpoint: Checkpoint | None
    summary: dict | None


def read_run(folder, in_place: bool = True) -> RunFiles:
    """Read a run folder <out>/<task>/<label>/seed<k> and check it as the runner does before it
    resumes or skips a run, without its lock and writing nothing (a run being written may be
    read): config.yaml parses, its settings are of allowed types and values (`check_settings`)
    and (in_place) it names this folder's run (`run_identity`; a run copied elsewhere on its own
    is read with in_place=False); the checkpoint's digest holds, and it was written by this
    configuration and run; the metrics rows are this run's, in order, unedited, cover the
    iterations before the checkpoint and none past the configured iterations
    (`check_rows_within`); a finished run is whole and its summary's final values are its last
    row's (`check_finished`). Raises NotARun (no folder, no config.yaml) or Damaged, one line
    naming the file and why."""
    folder = pathlib.Path(folder)
    if not folder.is_dir():
        raise NotARun(f"{folder} is not a run folder (not a directory)")
    path = folder / "config.yaml"
    if not path.is_file():
        raise NotARun(f"{folder} is not a run folder (no config.yaml)")
    config = _read_parsed(path, _parse_yaml_mapping)
    check_settings(config, path)
    identity = run_identity(config, folder, in_place)
    summary = _read_parsed(folder / "summary.json", _parse_summary) if (folder / "summary.json").exists() else None
    ckpt = None
    if (folder / "checkpoint.npz").exists():
        ckpt = check_checkpoint(read_checkpoint(folder / "checkpoint.npz"), config, folder / "checkpoint.npz", need_identity=False)
    rows = parse_metrics(folder / "metrics.jsonl", config.get("run_id"), torn_tail_ok=summary is None)
    check_rows_within(rows, config, folder / "metrics.jsonl")
    if summary is not None:
        check_finished(folder, config, summary, ckpt, rows)
    elif ckpt is not None:
        check_rows(rows, ckpt, folder / "metrics.jsonl")
    return RunFiles(folder, config, identity, rows, ckpt, summary)


def experiment_of(files: RunFiles) -> Experiment:
    """The Experiment a run's config.yaml describes (out= the folder's root). Raises Damaged,
    naming the value, where a setting is of the wrong type or not one this version accepts."""
    import dataclasses

    exp = _experiment(files.config, files.folder / "config.yaml")
    return dataclasses.replace(exp, run=dataclasses.replace(exp.run, out=str(files.folder.parent.parent.parent)))


# --------------------------------------------------------------------------- the folder


def _remove_folder(path: pathlib.Path) -> None:
    """Delete a staging or swapped-out run folder. A symbolic link in its place (a seed folder the
    user linked elsewhere, swapped out by overwrite=true) is removed, never followed: what it
    points at is the user's (rmtree refuses links, and the swap used to stall on one)."""
    if path.is_symlink():
        path.unlink()
    elif path.is_dir():
        shutil.rmtree(path)


def _staged(partial: pathlib.Path) -> bool:
    """A staging folder whose run wrote its first checkpoint (config.yaml comes after checkpoint.npz)."""
    return (partial / "config.yaml").is_file() and (partial / "checkpoint.npz").is_file()


class RunFolder:
    """One seed's run folder and every file of it. Reading methods raise Damaged; nothing here
    deletes results except the swap of a staged fresh run into place (`checkpoint`) and the repair
    of an interrupted swap (`acquire`)."""

    def __init__(self, exp: Experiment):
        # Everything the folder needs of the experiment, read once: from here on the store
        # works from these values and never calls back into the configuration.
        self.exp = exp
        self.config, self.identity = exp.to_dict(), exp.identity()
        self.out, self.iterations, self.overwrite = exp.run.out, exp.run.iterations, exp.run.overwrite
        self.keep_checkpoints = exp.run.keep_checkpoints
        self.name, self.path = exp.name, exp.folder
        self.partial, self.old = (self.path.with_name(self.path.name + suffix) for suffix in STAGING_SUFFIXES)
        self.lock_path = self.path.with_name(self.path.name + ".lock")
        self.owner_path = self.path.with_name(self.path.name + ".owner")
        self._lock = None
        self._writing: pathlib.Path | None = None  # where this process writes: the run, or its staging folder
        self.run_id: str | None = None
        self._rows_hash = hashlib.sha256()  # of the rows written so far (`rows_digest`), for the next checkpoint
        self._checkpoint_digest: str | None = None  # of the last checkpoint written or resumed from, for the summary

    # ---- what is there (no lock needed) --------------------------------------------------------
    def _current(self) -> pathlib.Path:
        """The folder that holds the run as `_repair` leaves it: a staging folder that holds its
        config.yaml (a swap a kill interrupted, which `_repair` finishes), else seed<k>, else a
        swapped-out seed<k>.old (which `_repair` moves back). Only read without the lock where the
        folder cannot be repaired (a read-only file system)."""
        if _staged(self.partial) and not (self.path.exists() and self.old.exists()):
            return self.partial
        return self.old if not self.path.exists() and self.old.is_dir() else self.path

    def _leftovers(self) -> bool:
        """Whether a killed writer left something for `_repair`: a staging or swapped-out folder, temp files."""
        if os.path.lexists(self.partial) or os.path.lexists(self.old):
            return True
        if any(self.path.parent.glob(f".{self.owner_path.name}.tmp*")):
            return True
        return bool(self._temp_files())

    def _temp_files(self) -> list[pathlib.Path]:
        """The temp files killed atomic writes left in the run folder and its kept checkpoints."""
        folders = [d for d in (self.path, self.path / KEPT_CHECKPOINTS) if d.is_dir()]
        return [f for d in folders for f in d.iterdir() if _TEMP.match(f.name)]

    def repair(self) -> None:
        """Repair what a killed writer left (`_repair`), under the lock, if anything. Raises Busy
        while a live process writes the run; on a file system this process cannot write, leaves
        the folder as it is (it is then read as `_repair` would leave it)."""
        if self._lock is not None or not self._leftovers():
            return
        try:
            self.acquire()
        except OSError as e:
            if e.errno in (errno.EROFS, errno.EACCES, errno.EPERM):
                return
            raise
        self.release()

    def _read(self, name: str, parse):
        return _read_parsed(self._current() / name, parse)

    def saved_config(self) -> dict | None:
        """config.yaml as written (settings + run_id), or None when there is none. Raises Damaged."""
        if not (self._current() / "config.yaml").exists():
            return None
        return self._read("config.yaml", _parse_yaml_mapping)

    def summary(self) -> dict:
        return self._read("summary.json", _parse_summary)

    def mode(self) -> str:
        """"skip" (finished, and checked), "resume" (a checkpoint of this configuration) or "fresh".
        Raises ConfigError when the folder holds a run of another configuration (and overwrite is
        off), Damaged when its files contradict each other."""
        from mjx_mips.validation import ConfigError

        for p in (self.path, self.old, self.partial):
            if os.path.lexists(p) and not p.is_dir():
                raise ConfigError("out", self.out, f"{p} is a file (or a broken link) where a run folder goes: move it away")
        self.repair()
        if self.overwrite:
            return "fresh"
        here = self._current()
        config = self.saved_config()
        if config is None:
            if here.is_dir() and any(here.iterdir()):
                raise _damaged(here, "holds files but no config.yaml (nothing was deleted)")
            return "fresh"  # no checkpoint was ever written: nothing to keep
        saved, mine = identity_of(config), self.identity
        if saved != mine:
            # config.yaml edited by hand, or a run of another configuration?  The checkpoint,
            # written with config.yaml and digested, says which.
            self._checked_checkpoint(config)
            raise ConfigError(
                "out", self.out,
                f"{here} holds a run with another configuration ({', '.join(differences(saved, mine))}); "
                "pass overwrite=true to replace it or choose another out= or label=",
            )
        if (here / "summary.json").exists():
            self._check_finished(config)
            return "skip"
        if (here / "checkpoint.npz").exists():
            self._checked_rows(here, config, self._checked_checkpoint(config))
            return "resume"
        raise _damaged(here, "has a config.yaml but no checkpoint.npz")

    def _checked_checkpoint(self, config: dict) -> Checkpoint:
        """The checkpoint, verified against the folder's configuration (config.yaml) and run id.
        Raises Damaged."""
        path = self._current() / "checkpoint.npz"
        if not path.exists():
            raise _damaged(path.parent, "has a config.yaml but no checkpoint.npz")
        return check_checkpoint(read_checkpoint(path), config, path)

    def _checked_rows(self, here: pathlib.Path, config: dict, ckpt: Checkpoint) -> list[dict]:
        """The metrics rows of a resumable run: they cover every iteration before the checkpoint's, unedited."""
        return check_rows(parse_metrics(here / "metrics.jsonl", config.get("run_id")), ckpt, here / "metrics.jsonl")

    def _check_finished(self, config: dict) -> None:
        """A finished run is whole (`check_finished`). Raises Damaged."""
        here = self._current()
        rows = parse_metrics(here / "metrics.jsonl", config.get("run_id"), torn_tail_ok=False)
        check_finished(here, config, self.summary(), self._checked_checkpoint(config), rows)

    # ---- the lock ------------------------------------------------------------------------------
    def acquire(self) -> None:
        """Hold the run's lock (non-blocking), then repair what a killed holder left: an
        interrupted swap, temp files. Raises Busy naming the holder."""
        from filelock import FileLock, Timeout

        self.path.parent.mkdir(parents=True, exist_ok=True)
        lock = FileLock(str(self.lock_path))
        try:
            lock.acquire(timeout=0)
        except Timeout:
            raise self._busy() from None
        self._lock = lock
        try:
            self._repair()
            atomic_write(self.owner_path, json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                                                      "since": time.strftime("%Y-%m-%d %H:%M:%S")}).encode())
        except BaseException:
            self.release()
            raise

    def _busy(self) -> Busy:
        try:
            owner = json.loads(read_regular(self.owner_path, 2**16))
            who = f"pid {owner['pid']} on {owner['host']} since {owner['since']}"
        except (OSError, ValueError, KeyError, TypeError):
            who = "another process"
        return Busy(f"{self.path} is being written by {who}: wait for it to finish, or choose another out= or label=")

    def _repair(self) -> None:
        """Under the lock: finish or undo a swap a kill interrupted, delete a dead staging folder
        and dead temp files. Each step is one rename or one deletion, in the swap's own order, so a
        kill during the repair leaves a state this repairs in turn."""
        if _staged(self.partial):  # the new run had written its first checkpoint: finish its swap
            if self.path.exists() and not self.old.exists():
                os.replace(self.path, self.old)
            if not self.path.exists():
                os.replace(self.partial, self.path)
        if self.partial.is_dir() or self.partial.is_symlink():
            _remove_folder(self.partial)  # a fresh run killed before its first checkpoint: nothing to keep
        if self.old.is_dir() or self.old.is_symlink():
            if self.path.exists():
                _remove_folder(self.old)  # the new run is in place: the old one was being deleted
            else:
                os.replace(self.old, self.path)  # no new run to put in place: the old run back
        for f in self._temp_files():
            f.unlink(missing_ok=True)
        for f in self.path.parent.glob(f".{self.owner_path.name}.tmp*"):
            f.unlink(missing_ok=True)

    def release(self) -> None:
        if self._lock is not None:
            try:
                self.owner_path.unlink(missing_ok=True)
            finally:
                self._lock.release()
                self._lock = None

    def check_free(self) -> None:
        """Raise Busy (naming the holder) if a live process holds the run's lock right now. Only
        probes the lock (flock on a read-only descriptor, as filelock's): writes nothing."""
        import fcntl

        try:
            fd = os.open(self.lock_path, os.O_RDONLY)
        except OSError:
            return  # no lock file: nobody holds it
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise self._busy() from None
        except OSError:
            pass  # a file system where a read-only descriptor cannot be locked: acquire() tells
        finally:
            os.close(fd)

    # ---- writing the run (under the lock) ---------------------------------------------------------
    def begin(self, like_state) -> tuple[Any, int, list[dict]]:
        """Start writing: resume from the checkpoint, or stage a fresh run. like_state: a state of
        this configuration (the structure to restore into). -> (state or None for a fresh run, the
        iteration to start at, the metrics rows so far). Raises Damaged."""
        if self.mode() == "resume":
            config = self.saved_config()
            ckpt = self._checked_checkpoint(config)
            state = restore_state(ckpt, like_state, self.path / "checkpoint.npz")
            self.run_id = config.get("run_id")
            rows = self._checked_rows(self.path, config, ckpt)[: ckpt.iteration]  # rows after the last checkpoint are redone
            atomic_write(self.path / "metrics.jsonl", "".join(json.dumps(r) + "\n" for r in rows).encode())
            self._rows_hash = hashlib.sha256(b"".join(_row_bytes(r) for r in rows))
            self._checkpoint_digest = ckpt.digest
            self._writing = self.path
            return state, ckpt.iteration, rows
        shutil.rmtree(self.partial, ignore_errors=True)  # leftovers of an earlier attempt
        self.partial.mkdir(parents=True)
        self._writing, self.run_id = self.partial, uuid.uuid4().hex
        self._rows_hash = hashlib.sha256()
        return None, 0, []

    @property
    def staging(self) -> bool:
        """True while a fresh run is written into its staging folder (before its first checkpoint)."""
        return self._writing == self.partial

    def append(self, row: dict) -> dict:
        """Append one metrics row (the run's id added). -> the row as written."""
        row = row | {"run_id": self.run_id}
        with open(self._writing / "metrics.jsonl", "a") as log:
            log.write(json.dumps(row) + "\n")
        self._rows_hash.update(_row_bytes(row))
        return row

    def checkpoint(self, state, iteration: int) -> None:
        """Save the state after `iteration` iterations. A fresh run's first checkpoint also writes
        its config.yaml and swaps the run into place (replacing what was there)."""
        data, self._checkpoint_digest = checkpoint_file(state, iteration, self.identity, self.run_id, self._rows_hash.hexdigest())
        if self.keep_checkpoints:  # first, so that checkpoint.npz is never newer than the kept ones
            kept = self._writing / KEPT_CHECKPOINTS
            kept.mkdir(exist_ok=True)
            atomic_write(kept / kept_checkpoint_name(iteration), data)
        atomic_write(self._writing / "checkpoint.npz", data)
        if self.staging:
            config = self.config | {"run_id": self.run_id}
            atomic_write(self.partial / "config.yaml", yaml.safe_dump(config, sort_keys=False).encode())
            if self.path.exists():
                os.replace(self.path, self.old)
            os.replace(self.partial, self.path)
            try:
                _remove_folder(self.old)
            except OSError:
                pass  # left for the next start's _repair: the new run is in place
            self._writing = self.path

    def finish(self, summary: dict) -> None:
        """Write summary.json (the run's id, its rows' digest, its final checkpoint's and its own
        added: `check_summary`): the run is finished."""
        summary = summary | {"run_id": self.run_id, "rows_digest": self._rows_hash.hexdigest()}
        if self._checkpoint_digest is not None:
            summary["checkpoint_digest"] = self._checkpoint_digest
        summary["digest"] = summary_digest(summary)
        atomic_write(self.path / "summary.json", (json.dumps(summary, indent=1) + "\n").encode())

    def close(self) -> None:
        """Stop writing; a fresh run that never reached its first checkpoint leaves nothing behind,
        and a swap an interrupt stopped half-way is finished (`_repair`)."""
        try:
            if self.staging:
                self._repair()
        finally:
            self._writing = None
