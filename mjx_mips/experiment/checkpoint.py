"""A checkpoint file: the search state by name, its iteration, configuration, run id, the digest
of the metrics rows before it and a digest of all it holds (format 3); formats 1 and 2 still load.
"""
from __future__ import annotations

import hashlib
import io
import json
import pathlib
import zipfile
from typing import NamedTuple

import numpy as np

from mjx_mips.experiment.errors import damaged, why_damaged
from mjx_mips.experiment.files import read_regular

KEPT_CHECKPOINTS = "checkpoints"  # keep_checkpoints=true: <run>/checkpoints/it<iteration>.npz


def kept_checkpoint_name(iteration: int) -> str:
    """The file name of the checkpoint kept after `iteration` iterations (zero-padded: sorts by iteration)."""
    return f"it{iteration:05d}.npz"


CHECKPOINT_FORMAT = 3  # 3: format 2 + the digest of the metrics rows before it; 2: arrays by name
                       # ("state.promp.mu_w"), run id, digest; 1: leaf0, leaf1, ...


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
        raise damaged(path, why_damaged(e)) from None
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
        raise damaged(path, why_damaged(e)) from None
    if _digest(fmt, iteration, identity_json, run_id, files, rows) != digest:
        raise damaged(path, "is damaged (its digest does not match its contents)")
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
        raise damaged(path, "holds other arrays than this configuration's state")
    saved = [ckpt.arrays[n] for n in names]
    if any(np.shape(new) != np.shape(old) for new, old in zip(saved, leaves)):
        raise damaged(path, "holds arrays of other shapes than this configuration's")
    restored = [jax.numpy.asarray(x, dtype=np.asarray(old).dtype) for x, old in zip(saved, leaves)]
    return jax.tree.unflatten(treedef, restored)

