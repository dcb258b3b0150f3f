"""A run's folder on disk: its files, their checks, and the lock that keeps two runs out of it.

    <out>/<task>/<label>/seed<k>/        the run
        config.yaml      the resolved configuration (written with the first checkpoint)
        metrics.jsonl    one JSON line per iteration, rows 0, 1, 2, ... in order
        checkpoint.npz   search state, iteration, and the configuration it belongs to
        summary.json     written last: its presence marks a finished run
    <out>/<task>/<label>/seed<k>.lock    held (flock, via filelock) by the process writing the run
    <out>/<task>/<label>/seed<k>.owner   who holds it: pid, host, start time
    <out>/<task>/<label>/seed<k>.partial a fresh run until its first checkpoint

Every file is replaced atomically (temp file + fsync + rename; the temp file is removed if the
write fails), so a run killed at any instant leaves the old or the new version, never a torn one,
except for the last line of metrics.jsonl, which is appended and may be torn: it is dropped.

A fresh run (a new one, or overwrite=true of an old one) is written into seed<k>.partial and
moved into place at its first checkpoint, so a run that fails before it has anything to keep
(bad values found late, out of memory, a kill) leaves an existing run as it was.

Anything else found damaged or inconsistent (a file that does not parse, metrics rows that do not
cover the iterations before the checkpoint, a checkpoint of another configuration) raises
`Damaged` and deletes nothing; overwrite=true starts the run again.
"""
from __future__ import annotations

import io
import json
import os
import pathlib
import shutil
import socket
import time
import zipfile

import numpy as np
import yaml

from mjx_mips.experiment.config import Experiment, identity_of
from mjx_mips.validation import ConfigError


class RunError(RuntimeError):
    """The run cannot go on; the message (one line) says why. exit_status: what the CLI exits with."""

    exit_status = 3


class Busy(RunError):
    """Another live process is writing this run."""

    exit_status = 4


class Damaged(RunError):
    """A file of the run folder does not parse or contradicts another; nothing was deleted."""

    exit_status = 5


def run_dir(exp: Experiment) -> pathlib.Path:
    return pathlib.Path(exp.run.out) / exp.run.task / exp.label / f"seed{exp.run.seed}"


def atomic_write(path: pathlib.Path, data: bytes) -> None:
    """Write data to path so that readers see the old or the new file, never a partial one."""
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


class RunFolder:
    """One seed's run folder. Reading methods raise Damaged; nothing here deletes results except
    `promote` (the staged fresh run replacing the old one) and `discard_partial`."""

    def __init__(self, exp: Experiment):
        self.exp = exp
        self.path = run_dir(exp)
        self.partial = self.path.with_name(self.path.name + ".partial")
        self.old = self.path.with_name(self.path.name + ".old")
        self.lock_path = self.path.with_name(self.path.name + ".lock")
        self.owner_path = self.path.with_name(self.path.name + ".owner")
        self._lock = None

    # ---- what is there ----------------------------------------------------------------------
    def recover(self) -> None:
        """Finish a promotion a kill interrupted between its two renames."""
        if not self.path.exists() and self.old.exists():
            os.replace(self.old, self.path)

    def _read(self, name: str, parse):
        path = self.path / name
        try:
            return parse(path.read_bytes())
        except (ValueError, KeyError, EOFError, zipfile.BadZipFile, yaml.YAMLError, UnicodeDecodeError) as e:
            raise Damaged(f"{path} is damaged ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}); "
                          "overwrite=true starts this run again") from None

    def saved_identity(self) -> dict | None:
        if not (self.path / "config.yaml").exists():
            return None
        saved = self._read("config.yaml", yaml.safe_load)
        if not isinstance(saved, dict):
            raise Damaged(f"{self.path / 'config.yaml'} is damaged (not a mapping); overwrite=true starts this run again")
        return identity_of(saved)

    def summary(self) -> dict:
        s = self._read("summary.json", json.loads)
        if not isinstance(s, dict) or "final" not in s:
            raise Damaged(f"{self.path / 'summary.json'} is damaged (no final metrics); overwrite=true starts this run again")
        return s

    def mode(self) -> str:
        """"skip" (finished), "resume" (a checkpoint of this configuration) or "fresh". Raises
        ConfigError when the folder holds a run of another configuration (and overwrite is off)."""
        self.recover()
        if self.exp.run.overwrite:
            return "fresh"
        saved = self.saved_identity()
        if saved is None:
            return "fresh"  # no checkpoint was ever written: nothing to keep
        if saved != self.exp.identity():
            raise ConfigError(
                "out", self.exp.run.out,
                f"{self.path} holds a run with another configuration ({', '.join(differences(saved, self.exp.identity()))}); "
                "pass overwrite=true to replace it or choose another out= or label=",
            )
        if (self.path / "summary.json").exists():
            self.summary()  # parses, or Damaged
            return "skip"
        if (self.path / "checkpoint.npz").exists():
            return "resume"
        raise Damaged(f"{self.path} has a config.yaml but no checkpoint.npz; overwrite=true starts this run again")

    # ---- the lock ---------------------------------------------------------------------------
    def acquire(self) -> None:
        """Hold the run's lock (non-blocking). Raises Busy naming the holder."""
        from filelock import FileLock, Timeout

        self.path.parent.mkdir(parents=True, exist_ok=True)
        lock = FileLock(str(self.lock_path))
        try:
            lock.acquire(timeout=0)
        except Timeout:
            try:
                owner = json.loads(self.owner_path.read_text())
                who = f"pid {owner['pid']} on {owner['host']} since {owner['since']}"
            except (OSError, ValueError, KeyError):
                who = "another process"
            raise Busy(f"{self.path} is being written by {who}: wait for it to finish, or choose another out= or label=") from None
        self._lock = lock
        atomic_write(self.owner_path, json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                                                  "since": time.strftime("%Y-%m-%d %H:%M:%S")}).encode())

    def release(self) -> None:
        if self._lock is not None:
            self.owner_path.unlink(missing_ok=True)
            self._lock.release()
            self._lock = None

    def check_free(self) -> None:
        """Raise Busy (naming the holder) if a live process holds the run's lock right now."""
        if self.lock_path.exists():
            self.acquire()
            self.release()

    # ---- writing a run ----------------------------------------------------------------------
    def start_fresh(self) -> pathlib.Path:
        """An empty staging folder for a fresh run (leftovers of an earlier attempt removed)."""
        shutil.rmtree(self.partial, ignore_errors=True)
        self.partial.mkdir(parents=True)
        return self.partial

    def promote(self) -> pathlib.Path:
        """Move the staged fresh run into place, replacing what was there. -> the run's folder."""
        if self.path.exists():
            os.replace(self.path, self.old)
        os.replace(self.partial, self.path)
        shutil.rmtree(self.old, ignore_errors=True)
        return self.path

    def discard_partial(self) -> None:
        shutil.rmtree(self.partial, ignore_errors=True)


def save_checkpoint(folder: pathlib.Path, state, iteration: int, identity: dict) -> None:
    import jax

    leaves = [np.asarray(x) for x in jax.tree.leaves(state)]
    buf = io.BytesIO()
    np.savez(buf, iteration=np.asarray(iteration), config=np.asarray(json.dumps(identity, sort_keys=True)),
             **{f"leaf{i}": x for i, x in enumerate(leaves)})
    atomic_write(folder / "checkpoint.npz", buf.getvalue())


def load_checkpoint(folder: pathlib.Path, like_state, identity: dict | None):
    """The state saved by save_checkpoint, in the structure of like_state. -> (state, iteration).
    Raises Damaged if the file does not load, holds other shapes, or belongs to another
    configuration than `identity` (None: any configuration, e.g. to look at a run)."""
    import jax

    path = folder / "checkpoint.npz"
    leaves, treedef = jax.tree.flatten(like_state)
    try:
        with np.load(path) as z:
            iteration = int(z["iteration"])
            saved_identity = json.loads(str(z["config"])) if identity is not None else None
            saved = [z[f"leaf{i}"] for i in range(len(leaves))]
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as e:
        raise Damaged(f"{path} is damaged ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}); "
                      "overwrite=true starts this run again") from None
    if identity is not None and saved_identity != identity:
        raise Damaged(f"{path} was written by another configuration ({', '.join(differences(saved_identity, identity))}); "
                      "overwrite=true starts this run again")
    for new, old in zip(saved, leaves):
        if np.shape(new) != np.shape(old):
            raise Damaged(f"{path} holds arrays of other shapes than this configuration's; overwrite=true starts this run again")
    restored = [jax.numpy.asarray(x, dtype=np.asarray(old).dtype) for x, old in zip(saved, leaves)]
    return jax.tree.unflatten(treedef, restored), iteration


def read_metrics(folder: pathlib.Path, upto: int) -> list[dict]:
    """Rows 0 .. upto-1 of metrics.jsonl, checked: every complete line parses and the rows are the
    iterations 0, 1, 2, ... in order, covering at least 0 .. upto-1 (rows after upto, written
    after the last checkpoint, are redone and dropped; so is a last line torn by a kill).
    Raises Damaged otherwise."""
    path = folder / "metrics.jsonl"
    text = path.read_text() if path.exists() else ""
    lines = text.split("\n")
    complete = lines[:-1]  # the part after the last newline is empty or a torn, unfinished row
    rows = []
    for n, line in enumerate(complete, 1):
        try:
            row = json.loads(line)
            ok = isinstance(row, dict) and row.get("iteration") == len(rows)
        except ValueError:
            ok = False
        if not ok:
            raise Damaged(f"{path} line {n} is not the row of iteration {len(rows)}; overwrite=true starts this run again")
        rows.append(row)
    if len(rows) < upto:
        raise Damaged(f"{path} covers iterations 0..{len(rows) - 1} but the checkpoint is at iteration {upto}; "
                      "overwrite=true starts this run again")
    return rows[:upto]
