"""The run folder's life: `RunFolder`, the one writer of a run's files, its lock, staging and swap
(the layout and the guarantees: store.py's module docstring)."""
from __future__ import annotations

import errno
import hashlib
import json
import os
import pathlib
import shutil
import socket
import time
import uuid
from typing import Any

import yaml

from mjx_mips.experiment.checkpoint import KEPT_CHECKPOINTS, Checkpoint, checkpoint_file, kept_checkpoint_name, read_checkpoint, restore_state
from mjx_mips.experiment.checks import (STAGING_SUFFIXES, check_checkpoint, check_finished, check_rows, differences,
                                        parse_metrics, parse_summary, parse_yaml_mapping, read_parsed, row_bytes, summary_digest)
from mjx_mips.experiment.config import Experiment, identity_of
from mjx_mips.experiment.errors import Busy, damaged
from mjx_mips.experiment.files import TEMP_FILE, atomic_write, read_regular



def _remove_folder(path: pathlib.Path) -> None:
    """Delete a staging or swapped-out run folder. A symbolic link in its place (a seed folder the
    user linked elsewhere, swapped out by overwrite=true) is removed, never followed: what it
    points at is the user's (rmtree refuses links, and the swap used to stall on one)."""
    if path.is_symlink():
        path.unlink()
    elif path.is_dir():
        shutil.rmtree(path)


def holder(owner_path: pathlib.Path) -> str:
    """Who holds a run's lock, as its owner record (seed<k>.owner) says: "pid P on HOST since
    TIME", or "another process" where there is no readable record."""
    try:
        owner = json.loads(read_regular(owner_path, 2**16))
        return f"pid {owner['pid']} on {owner['host']} since {owner['since']}"
    except (OSError, ValueError, KeyError, TypeError):
        return "another process"


def lock_run(lock_path: pathlib.Path) -> int | None:
    """Hold a run's lock as RunFolder.acquire does (an exclusive flock, not waiting, which
    filelock's lock is), for a process that reads the run and must keep its writers out (packing).
    Its folder is never made: -> the locked descriptor (close it to release), or None where the
    lock file is not there and cannot be made (a read-only folder, where no writer can lock the
    run either). Raises Busy, naming the holder, where another process holds it."""
    import fcntl

    try:
        fd = os.open(lock_path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
    except OSError as e:
        if e.errno not in (errno.EACCES, errno.EROFS, errno.EPERM):
            raise
        try:
            fd = os.open(lock_path, os.O_RDONLY | os.O_CLOEXEC)
        except FileNotFoundError:
            return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        run = lock_path.with_suffix("")
        raise Busy(f"{run} is being written by {holder(run.with_name(run.name + '.owner'))}: wait for it to finish") from None
    except BaseException:
        os.close(fd)
        raise
    return fd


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
        return [f for d in folders for f in d.iterdir() if TEMP_FILE.match(f.name)]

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
        return read_parsed(self._current() / name, parse)

    def saved_config(self) -> dict | None:
        """config.yaml as written (settings + run_id), or None when there is none. Raises Damaged."""
        if not (self._current() / "config.yaml").exists():
            return None
        return self._read("config.yaml", parse_yaml_mapping)

    def summary(self) -> dict:
        return self._read("summary.json", parse_summary)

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
                raise damaged(here, "holds files but no config.yaml (nothing was deleted)")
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
        raise damaged(here, "has a config.yaml but no checkpoint.npz")

    def _checked_checkpoint(self, config: dict) -> Checkpoint:
        """The checkpoint, verified against the folder's configuration (config.yaml) and run id.
        Raises Damaged."""
        path = self._current() / "checkpoint.npz"
        if not path.exists():
            raise damaged(path.parent, "has a config.yaml but no checkpoint.npz")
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
        return Busy(f"{self.path} is being written by {holder(self.owner_path)}: wait for it to finish, or choose another out= "
                    "or label=")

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
            self._rows_hash = hashlib.sha256(b"".join(row_bytes(r) for r in rows))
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
        self._rows_hash.update(row_bytes(row))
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
