"""A results root packed: its runs as one table, its folders as one archive beside it.

    python sweeps/pack.py results/cpu_runs             # beside it: cpu_runs.zip, .parquet, .csv.gz, .meta.json
    python sweeps/pack.py results/cpu_runs --remove    # and the folder removed, once the archive holds it
    python sweeps/pack.py --all results --remove       # every root under results/; which pages name which

`pack` reads the root as `load_runs(root, strict=True)` does (a damaged run refuses the packing,
naming it), makes the archive (`packed.archive_bytes`: every file of the root, byte for byte) and
checks it before anything is written: it holds every file as it is on disk, and `load_runs` reads
from it the DataFrame it read from the folder (the same rows, columns and dtypes); so does the
Parquet table read back. Then it writes, each file whole (`files.atomic_write`): the archive, the
table as Parquet and as CSV.gz (`tables.py`) and <root>.meta.json, how they were made (the
command, the date, the card the runs ran on as their summaries say, the runs' dates and versions,
the columns' kinds, each file's size and sha256). With remove, the folder goes last: each file
read again and found as it was packed, then deleted, then the folders, emptied; a file that
appeared or changed meanwhile stops it there, said in one line.

A root is refused (one line, NotPackable, exit status 2) where it is not a folder, is a run's
folder, holds no run, holds a link or anything but files and folders, or holds what a killed run
left (a staging .partial or .old folder, a temporary file: the run's command, run again, repairs
it); a run's lock held by a live process is Busy (4).
"""
from __future__ import annotations

import datetime
import fcntl
import hashlib
import json
import os
import pathlib
import platform
import re

from mjx_mips.experiment.checks import STAGING_SUFFIXES, enclosing_run, is_run_folder
from mjx_mips.experiment.errors import Busy, NotARun, RunError
from mjx_mips.experiment.files import TEMP_FILE, read_regular
from mjx_mips.experiment.packed import DEFAULT_FORMAT, FORMATS, archive_bytes, archive_from_bytes, archive_of
from mjx_mips.experiment.results import load_runs
from mjx_mips.experiment.store import atomic_write  # the store's name: what tests/_kill_at_write.py replaces
from mjx_mips.experiment.tables import csv_gz_bytes, parquet_bytes, table_from_bytes

ABOUT = ".meta.json"  # <root>.meta.json: how the table and the archive were made
_RUN_SIDE_FILE = re.compile(r"^seed\d+\.(lock|owner)$")  # beside a run folder: its lock, its holder's name


class NotPackable(RunError):
    """A folder that cannot be packed as it is; the message (one line) names it and why."""

    exit_status = 2


def outputs(root: pathlib.Path, fmt: str = DEFAULT_FORMAT) -> dict[str, pathlib.Path]:
    """The files packing `root` writes beside it: archive, parquet, csv, about."""
    return {"archive": root.with_name(root.name + fmt), "parquet": root.with_name(root.name + ".parquet"),
            "csv": root.with_name(root.name + ".csv.gz"), "about": root.with_name(root.name + ABOUT)}


def _held(lock: pathlib.Path) -> bool:
    """Whether a live process holds the lock (flock on a read-only descriptor, as RunFolder.check_free)."""
    try:
        fd = os.open(lock, os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return False
    except BlockingIOError:
        return True
    except OSError:
        return False
    finally:
        os.close(fd)


def root_files(root: pathlib.Path) -> tuple[list[str], list[pathlib.Path]]:
    """The files of a root to pack (names relative to it, '/' separated, sorted), and the run
    locks and owner records beside its run folders, which are not packed (nothing in them is a
    result) but go with the folder. Raises NotPackable (a link, something not a file or a folder,
    what a killed run left) or Busy (a lock held)."""
    packed, side = [], []
    for here, dirs, names in os.walk(root):
        base = pathlib.Path(here)
        for d in sorted(dirs):
            path = base / d
            if path.is_symlink():
                raise NotPackable(f"{path} is a symbolic link: an archive holds files, so copy what it points at into its place")
            if d.endswith(STAGING_SUFFIXES) and re.match(r"^seed\d+\.", d):
                raise NotPackable(f"{path} is left by a run that was stopped as it started or was replaced: "
                                  "run its command again (that repairs the folder), then pack")
        for n in sorted(names):
            path = base / n
            if os.path.islink(path) or not os.path.isfile(path):
                what = "a symbolic link" if os.path.islink(path) else "not a regular file"
                raise NotPackable(f"{path} is {what}: a root to pack holds files and folders only")
            if TEMP_FILE.match(n):
                raise NotPackable(f"{path} is a temporary file a killed write left: run the command that wrote it again, then pack")
            if _RUN_SIDE_FILE.match(n):
                lock = path.with_suffix(".lock")
                if _held(lock):
                    raise Busy(f"{path.with_suffix('')} is being written by another process: wait for it to finish, then pack")
                side.append(path)
                continue
            packed.append(path.relative_to(root).as_posix())
    return sorted(packed), side


def _cards(archive, df) -> dict:
    """What the runs' summaries say of where and when they ran: the card(s), the dates, the versions."""
    cards, dates, versions, unfinished = set(), set(), {}, 0
    for (task, label, seed), _ in df.groupby(["task", "label", "seed"]):
        member = f"{task}/{label}/seed{seed}/summary.json"
        if member not in archive.files:
            unfinished += 1
            continue
        summary = json.loads(archive.read(member))
        said = summary.get("versions") or {}
        cards.add(str(said.get("device") or summary.get("device") or "unknown"))
        if summary.get("date"):
            dates.add(str(summary["date"]))
        for k in ("jax", "jaxlib", "mujoco", "mujoco_mjx"):
            if said.get(k):
                versions.setdefault(k, set()).add(str(said[k]))
    return {"card": ", ".join(sorted(cards)) or "unknown (no run finished)",
            "run_dates": (f"{min(dates)} .. {max(dates)}" if len(dates) > 1 else next(iter(dates))) if dates else "",
            "versions": {k: sorted(v) for k, v in sorted(versions.items())}, "unfinished_runs": unfinished}


def _software() -> dict:
    from importlib import metadata

    def version(name: str) -> str | None:
        try:
            return metadata.version(name)
        except metadata.PackageNotFoundError:
            return None

    return {"python": platform.python_version(), "platform": platform.platform(), "mjx-mips": version("mjx-mips"),
            "pandas": version("pandas"), "pyarrow": version("pyarrow")}


def _same(a, b) -> bool:
    """Two DataFrames hold the same columns, dtypes and values (NaN equal to NaN)."""
    return list(a.columns) == list(b.columns) and list(a.dtypes) == list(b.dtypes) and a.equals(b)


def _digest(data: bytes) -> dict:
    return {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}


def pack(root, fmt: str = DEFAULT_FORMAT, command: str = "", remove: bool = False) -> dict:
    """Pack one results root (module docstring). -> <root>.meta.json's contents. Raises
    NotPackable, Busy, Damaged (a run of the root: load_runs' strict reading), OSError (a file
    that could not be written: nothing after it was written, the folder is kept)."""
    if fmt not in FORMATS:
        raise NotPackable(f"format {fmt!r}: choose one of {', '.join(FORMATS)}")
    root = pathlib.Path(root)
    if not root.is_dir() or root.is_symlink():
        packed = archive_of(root)
        raise NotPackable(f"{root} is packed already, in {packed}" if packed else f"{root} is not a folder of runs")
    if enclosing_run(root) is not None:
        raise NotPackable(f"{root} is a run's folder (or inside one): pack the root its runs are under")
    names, side = root_files(root)
    df = load_runs(root, strict=True)
    if df.empty:
        raise NotARun(f"{root} holds no run (<task>/<label>/seed<k>/metrics.jsonl): nothing to pack")
    contents = {n: read_regular(root / n) for n in names}
    data = archive_bytes(root.name, sorted(contents.items()), fmt)
    paths = outputs(root, fmt)
    # Checked before anything is written: the archive holds every file as it is, and reads as the folder did.
    archive = archive_from_bytes(paths["archive"], data)
    if set(archive.files) != set(names) or any(archive.read(n) != contents[n] for n in names):
        raise RuntimeError(f"the archive of {root} does not hold its files as they are (a bug: nothing was written)")
    if not _same(load_runs(archive.root, strict=True), df):
        raise RuntimeError(f"the archive of {root} does not read as its folder does (a bug: nothing was written)")
    now = datetime.datetime.now(datetime.timezone.utc)
    about = {"root": root.name, "command": command, "date": now.strftime("%Y-%m-%d %H:%M UTC")} | _cards(archive, df) | {
        "runs": int(df.groupby(["task", "label", "seed"]).ngroups), "rows": len(df),
        "tables": {"parquet": paths["parquet"].name, "csv": paths["csv"].name}, "archive": paths["archive"].name,
        "read_with": f"mjx_mips.experiment.results.load_runs({str(paths['parquet'])!r}) or load_runs({str(root)!r})",
        "software": _software()}
    table = parquet_bytes(df, about)
    if not _same(table_from_bytes(table), df):
        raise RuntimeError(f"the table of {root} does not read back as its rows (a bug: nothing was written)")
    csv = csv_gz_bytes(df)
    about = about | {"columns": {c: str(t) for c, t in zip(df.columns, df.dtypes)},
                     "files": {paths[k].name: _digest(b) for k, b in (("archive", data), ("parquet", table), ("csv", csv))}}
    for key, blob in (("archive", data), ("parquet", table), ("csv", csv)):
        atomic_write(paths[key], blob)
    atomic_write(paths["about"], (json.dumps(about, indent=1) + "\n").encode())  # last: it names the others
    if remove:
        remove_packed(root, contents, side)
    return about


def remove_packed(root: pathlib.Path, contents: dict[str, bytes], side: list[pathlib.Path]) -> None:
    """Delete the folder packed: each file first found as it was packed (else nothing is
    deleted), then deleted, the run locks and owner records beside (`root_files`), then the
    folders bottom up. Raises NotPackable where a file changed or appeared since the packing."""
    for name, data in contents.items():
        try:
            same = read_regular(root / name) == data
        except OSError:
            same = False
        if not same:
            raise NotPackable(f"{root / name} changed since it was packed: nothing was removed (pack again)")
    for name in contents:
        (root / name).unlink()
    for path in side:
        path.unlink(missing_ok=True)
    for here, _, _ in os.walk(root, topdown=False):  # bottom up: each folder emptied before its parent
        try:
            os.rmdir(here)
        except OSError:
            left = next(iter(sorted(os.listdir(here))), "?")
            raise NotPackable(f"{pathlib.Path(here) / left} appeared after the packing: it and its folder are left as they are") from None


def roots_under(results) -> list[pathlib.Path]:
    """The roots of runs directly under a results folder (folders holding <task>/<label>/seed<k> run folders)."""
    results = pathlib.Path(results)
    return [d for d in sorted(results.iterdir()) if d.is_dir() and not d.is_symlink()
            and any(is_run_folder(s) for s in d.glob("*/*/seed*"))]


def packed_roots(results) -> list[str]:
    """The names of the roots packed under a results folder (<name><format> archives there)."""
    results = pathlib.Path(results)
    return sorted({p.name[: -len(f)] for f in FORMATS for p in results.glob(f"*{f}") if p.is_file()})


def pages_naming(results, names: list[str]) -> dict[str, list[str]]:
    """{page: the roots it names} for every Markdown page under results (a root's name as a word:
    cpu_runs in results/cpu_runs/ or `cpu_runs/`, not in cpu_runs_long)."""
    results = pathlib.Path(results)
    out = {}
    for page in sorted(results.rglob("*.md")):
        text = page.read_text(errors="replace")
        named = [n for n in names if re.search(rf"(?<![\w]){re.escape(n)}(?![\w])", text)]
        if named:
            out[page.as_posix()] = named
    return out
