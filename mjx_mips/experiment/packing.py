"""A results root packed: its runs as one table, its folders as one archive beside it.

    python sweeps/pack.py results/cpu_runs             # beside it: cpu_runs.zip, .parquet, .meta.json
    python sweeps/pack.py results/cpu_runs --csv       # and cpu_runs.csv.gz (of a packed root: from its table)
    python sweeps/pack.py results/cpu_runs --remove    # and the folder removed, once the archive holds it
    python sweeps/pack.py --all results --remove       # every root under results/; which pages name which

`pack` holds the lock of every run of the root for its whole length (`folder.lock_run`, the lock
a run's writer takes, its empty lock file made where a run has none, as a writer makes it: no run
is resumed or replaced while it is packed), reads the root as
`load_runs(root, strict=True)` does (a damaged run refuses the packing, naming it), makes the
archive (`packed.archive_bytes`: every file and folder of the root, byte for byte) and checks it
before anything is written: it holds every file as it is on disk, and `load_runs` reads from it
the DataFrame it read from the folder (the same rows, columns and dtypes); so does the Parquet
table read back. An archive already beside the root (either format) must hold nothing the folder
lacks (a folder made again from part of it would otherwise replace it whole). Then it writes,
each file whole (`files.atomic_write`): the archive, the table as Parquet (`tables.py`), as
CSV.gz too where asked (csv=True) or where a CSV was beside the root already (it stays the
table's), and <root>.meta.json, how they were made (the command, the date, the card the runs
ran on as their summaries say, the runs' dates and versions, the columns' kinds, each file's size
and sha256); then fsyncs their folder, reads each back from disk and checks it is what was
written, and removes the archive of the other format if there was one (a root has one archive).

With remove, the folder goes last, in a way a kill at any instant leaves either the folder whole
(the next run packs it again, to the same bytes) or the archive as the root's only reading: every
folder is first checked removable (a read-only one keeps the folder whole: Unwritable, 6), then
the root is renamed to <root>.removing in one step, every file there is checked to be in the
archive read back from disk, byte for byte (a file that appeared or changed since: the folder is
renamed back, NotPackable), and only then deleted. A <root>.removing that a kill left is finished
by the same command run again (`finish_removal`: its files checked against the archive again).

A root is refused (one line, NotPackable, exit status 2) where it is not a folder, is named '.' or
'..' or with a control character, is a run's folder, holds no run, holds a link, anything but
files and folders, a name an archive would not hold as it is (a tab, a backslash), a file that
cannot be read, or what a killed run left (a staging .partial or .old folder, a temporary file:
the run's command, run again, repairs it); a run's lock held by a live process is Busy (4).
"""
from __future__ import annotations

import datetime
import errno
import hashlib
import json
import os
import pathlib
import platform
import re
from typing import NamedTuple

from mjx_mips.experiment.checks import SEED_FOLDER, STAGING_SUFFIXES, enclosing_run, is_run_folder
from mjx_mips.experiment.errors import Busy, Damaged, NotARun, RunError, Unwritable
from mjx_mips.experiment.files import TEMP_FILE, read_regular, sync_folder
from mjx_mips.experiment.folder import lock_run
from mjx_mips.experiment.packed import (DEFAULT_FORMAT, FORMATS, MAX_PACKED_BYTES, Archive, archive_bytes, archive_from_bytes,
                                        archive_of, archives_beside, name_problem, open_archive, unpack_line)
from mjx_mips.experiment.results import runs_frame
from mjx_mips.experiment.store import atomic_write  # the store's name: what tests/_kill_at_write.py replaces
from mjx_mips.experiment.tables import ABOUT, csv_gz_bytes, parquet_bytes, read_table, table_from_bytes

REMOVING = ".removing"  # <root>.removing: the folder of a root being removed, once its archive holds it
_RUN_SIDE_FILE = re.compile(r"^seed\d+\.(lock|owner)$")  # beside a run folder: its lock, its holder's name


class NotPackable(RunError):
    """A folder that cannot be packed as it is; the message (one line) names it and why."""

    exit_status = 2


def outputs(root: pathlib.Path, fmt: str = DEFAULT_FORMAT) -> dict[str, pathlib.Path]:
    """The files packing `root` writes beside it: archive, parquet, csv, about."""
    return {"archive": root.with_name(root.name + fmt), "parquet": root.with_name(root.name + ".parquet"),
            "csv": root.with_name(root.name + ".csv.gz"), "about": root.with_name(root.name + ABOUT)}


def removing_folder(root: pathlib.Path) -> pathlib.Path:
    """Where a root's folder lies while it is removed (`pack`'s module docstring)."""
    return root.with_name(root.name + REMOVING)


def check_root_name(root: pathlib.Path) -> None:
    """A root's path that packing can name its outputs after and say in one line. Raises NotPackable."""
    text = str(root)
    if not text.isprintable() or text != text.strip():
        raise NotPackable(f"{text!r}: a root's path must hold no control character (a newline, a tab, ...) "
                          "and no space at its start or end")
    if root.name in ("", ".", ".."):
        raise NotPackable(f"{text}: name the root by its own name, not '.' or '..' (its archive and tables are named "
                          f"after it, beside it: pack {os.path.basename(os.path.abspath(text)) or text} from the folder above)")
    why = name_problem(root.name)
    if why is not None:
        raise NotPackable(f"{text}: its name {why}; rename the folder to pack it")
    if root.name.endswith(REMOVING):
        raise NotPackable(f"{text} is what an interrupted pack --remove of {root.name[: -len(REMOVING)]} left: "
                          f"pack {root.with_name(root.name[: -len(REMOVING)])} --remove again to finish it")


class Tree(NamedTuple):
    """What a root holds, names relative to it, '/' separated, sorted. files: those packed.
    folders: every folder under it. runs: the run folders <task>/<label>/seed<k>. side: the run
    locks and owner records beside run folders, not packed (nothing in them is a result) but
    part of the folder."""

    files: tuple[str, ...]
    folders: tuple[str, ...]
    runs: tuple[str, ...]
    side: tuple[str, ...]


def _raise(e: OSError) -> None:
    raise e


def _unreadable(path, e: OSError) -> NotPackable:
    return NotPackable(f"{path} cannot be read ({e.strerror or e}): nothing was written")


def scan(root: pathlib.Path) -> Tree:
    """The Tree of a root. Raises NotPackable: a link, something not a file or a folder, a name an
    archive would not hold as it is (`packed.name_problem`), a folder that cannot be listed, what a
    killed run left."""
    files, folders, runs, side = [], [], [], []

    def relative(path: pathlib.Path) -> str:
        rel = path.relative_to(root).as_posix()
        why = name_problem(rel)
        if why is not None:
            raise NotPackable(f"{path!s:.200}: its name {why}: an archive would not hold it as it is; rename it, then pack")
        return rel

    try:
        for here, dirs, names in os.walk(root, onerror=_raise):
            base = pathlib.Path(here)
            for d in sorted(dirs):
                path = base / d
                if path.is_symlink():
                    raise NotPackable(f"{path} is a symbolic link: an archive holds files, so copy what it points at into its place")
                if d.endswith(STAGING_SUFFIXES) and re.match(r"^seed\d+\.", d):
                    raise NotPackable(f"{path} is left by a run that was stopped as it started or was replaced: "
                                      "run its command again (that repairs the folder), then pack")
                rel = relative(path)
                folders.append(rel)
                if SEED_FOLDER.match(d) and rel.count("/") == 2:
                    runs.append(rel)
            for n in sorted(names):
                path = base / n
                if os.path.islink(path) or not os.path.isfile(path):
                    what = "a symbolic link" if os.path.islink(path) else "not a regular file"
                    raise NotPackable(f"{path} is {what}: a root to pack holds files and folders only")
                if TEMP_FILE.match(n):
                    raise NotPackable(f"{path} is a temporary file a killed write left: run the command that wrote it again, then pack")
                (side if _RUN_SIDE_FILE.match(n) else files).append(relative(path))
    except OSError as e:
        raise _unreadable(getattr(e, "filename", None) or root, e) from None
    return Tree(*(tuple(sorted(x)) for x in (files, folders, runs, side)))


class _Locks:
    """The run locks packing holds (`folder.lock_run`), by path relative to the root; all
    released on leaving the `with` block."""

    def __init__(self, root: pathlib.Path):
        self.root, self.fds = root, {}
        self.unlockable = set()  # lock files not there that cannot be made (a read-only folder: no writer can lock it either)

    def __enter__(self) -> "_Locks":
        return self

    def __exit__(self, *exc) -> None:
        for fd in self.fds.values():
            os.close(fd)
        self.fds.clear()

    def take(self, names) -> None:
        """Hold each lock (names relative to the root). Raises Busy."""
        for name in sorted(set(names) - set(self.fds)):
            try:
                fd = lock_run(self.root / name)
            except FileNotFoundError:
                raise Busy(f"{self.root / name} went away while {self.root} was being packed (another pack --remove?): "
                           "nothing was written; pack again") from None
            if fd is None:
                self.unlockable.add(name)
            else:
                self.fds[name] = fd

    def held(self, name: str) -> bool:
        """Whether this holds the lock of the run whose lock or owner record is `name`."""
        return name.rsplit(".", 1)[0] + ".lock" in self.fds


def scan_locked(root: pathlib.Path, locks: _Locks) -> Tree:
    """The Tree of a root with the lock of each of its runs held (a run's lock, or a lock file of
    a run starting), scanned again until no run appeared since the locks were taken. Raises
    NotPackable, Busy."""
    for _ in range(8):
        tree = scan(root)
        wanted = {f"{r}.lock" for r in tree.runs} | {s for s in tree.side if s.endswith(".lock")}
        if wanted <= set(locks.fds) | locks.unlockable:
            return tree
        locks.take(wanted)
    raise Busy(f"{root}: runs keep starting in it: wait for them to finish, then pack")


def _read(path: pathlib.Path) -> bytes:
    """A file of the root, or NotPackable naming it (too large for a run's file, unreadable); Busy
    where it went away (another pack removing the root)."""
    try:
        return read_regular(path)
    except FileNotFoundError:
        raise Busy(f"{path} went away while it was being packed (another pack --remove?): nothing was written; pack again") from None
    except OSError as e:
        raise _unreadable(path, e) from None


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


def _archives_there(root: pathlib.Path) -> list[Archive]:
    """The archives already beside a root, opened. Raises Damaged where one does not read: it
    would be replaced, and what it holds cannot be told."""
    found = []
    for path in archives_beside(root):
        try:
            found.append(open_archive(path))
        except Damaged as e:
            raise Damaged(f"{path}, the archive already beside {root}, does not read ({str(e).splitlines()[0]}): packing would "
                          "replace it; move it away, then pack") from None
    return found


def refuse_loss(root: pathlib.Path, tree: Tree, archives: list[Archive]) -> None:
    """Refuse (NotPackable) to pack a folder where an archive already beside it holds a file or a
    folder the folder does not: the new archive would replace it, and what only it held would be
    lost (a root unpacked in part, then packed)."""
    have = {"", *tree.files, *tree.folders}
    for archive in archives:
        lost = sorted((set(archive.files) | set(archive.foreign) | set(archive.dirs)) - have)
        if not lost:
            continue
        runs = sorted({"/".join(m.split("/")[:3]) for m in lost if m.count("/") >= 2 and SEED_FOLDER.match(m.split("/")[2])})
        what = (f"{len(runs)} run{'s' if len(runs) > 1 else ''} the folder does not ({runs[0]}{', ...' if len(runs) > 1 else ''})"
                if runs else f"{lost[0]}, which the folder does not")
        raise NotPackable(f"{archive.path} holds {what}: packing {root} would lose {'them' if len(runs) > 1 else 'it'}; "
                          f"unpack the archive over the folder first ({unpack_line(archive.path)}), or move it away")


def _checked_archive(path: pathlib.Path, data: bytes, contents: dict[str, bytes], tree: Tree) -> Archive:
    """The Archive of data, which must hold every file of contents as it is and every folder of
    the tree. Raises RuntimeError (a bug) otherwise."""
    archive = archive_from_bytes(path, data)
    if set(archive.files) != set(contents) or any(archive.read(n) != contents[n] for n in contents) \
            or not set(tree.folders) <= archive.dirs:
        raise RuntimeError(f"the archive {path} does not hold the files of its folder as they are (a bug)")
    return archive


def _read_back(paths: dict[str, pathlib.Path], blobs: dict[str, bytes]) -> dict[str, bytes]:
    """Each file written read again from disk and found as written. -> {key: the bytes on disk}.
    Raises OSError (EIO) where one differs: the disk did not keep it."""
    disk = {}
    for key, blob in blobs.items():
        disk[key] = read_regular(paths[key], MAX_PACKED_BYTES)
        if disk[key] != blob:
            raise OSError(errno.EIO, "read back from disk, it differs from what was written", str(paths[key]))
    return disk


def pack(root, fmt: str = DEFAULT_FORMAT, command: str = "", remove: bool = False, csv: bool = False) -> dict:
    """Pack one results root (module docstring); csv: write <root>.csv.gz too (it is written
    anyway where one is beside the root). -> <root>.meta.json's contents (with
    "finished": the archive, where it only finished an interrupted removal). Raises NotPackable,
    Busy, Damaged (a run of the root: load_runs' strict reading; an archive beside it that does not
    read), Unwritable (the folder could not be removed: it is kept whole, or what is left of
    <root>.removing, all of it in the archive, is named), OSError (a file that could not be
    written: nothing after it was written, the folder is kept)."""
    if fmt not in FORMATS:
        raise NotPackable(f"format {fmt!r}: choose one of {', '.join(FORMATS)}")
    root = pathlib.Path(root)
    check_root_name(root)
    removing = removing_folder(root)
    if not os.path.lexists(root) and removing.is_dir() and not removing.is_symlink():
        if not remove:
            raise NotPackable(f"{removing} is what an interrupted pack --remove of {root} left: run that again "
                              f"(python sweeps/pack.py {root} --remove) to finish it")
        return finish_removal(root)
    if not root.is_dir() or root.is_symlink():
        packed = archive_of(root)
        raise NotPackable(f"{root} is packed already, in {packed}" if packed else f"{root} is not a folder of runs")
    if enclosing_run(root) is not None:
        raise NotPackable(f"{root} is a run's folder (or inside one): pack the root its runs are under")
    if remove and os.path.lexists(removing):
        finish_removal(root)  # what an earlier removal left beside the folder made again: only what the archive holds
    paths = outputs(root, fmt)
    csv = csv or os.path.lexists(paths["csv"])  # a CSV beside the root is kept the table's copy, never left stale
    with _Locks(root) as locks:
        tree = scan_locked(root, locks)
        df = runs_frame(root, strict=True)
        if df.empty:
            raise NotARun(f"{root} holds no run (<task>/<label>/seed<k>/metrics.jsonl): nothing to pack")
        contents = {n: _read(root / n) for n in tree.files}
        there = _archives_there(root)
        refuse_loss(root, tree, there)
        data = archive_bytes(root.name, sorted(contents.items()), fmt, tree.folders)
        # Checked before anything is written: the archive holds every file as it is, and reads as the folder did.
        archive = _checked_archive(paths["archive"], data, contents, tree)
        if not _same(runs_frame(archive.root, strict=True), df):
            raise RuntimeError(f"the archive of {root} does not read as its folder does (a bug: nothing was written)")
        now = datetime.datetime.now(datetime.timezone.utc)
        about = {"root": root.name, "command": command, "date": now.strftime("%Y-%m-%d %H:%M UTC")} | _cards(archive, df) | {
            "runs": int(df.groupby(["task", "label", "seed"]).ngroups), "rows": len(df),
            "tables": {"parquet": paths["parquet"].name} | ({"csv": paths["csv"].name} if csv else {}),
            "archive": paths["archive"].name,
            "read_with": f"mjx_mips.experiment.results.load_runs({str(paths['parquet'])!r}) or load_runs({str(root)!r})",
            "software": _software()}
        table = parquet_bytes(df, about)
        if not _same(table_from_bytes(table), df):
            raise RuntimeError(f"the table of {root} does not read back as its rows (a bug: nothing was written)")
        blobs = {"archive": data, "parquet": table} | ({"csv": csv_gz_bytes(df)} if csv else {})
        about = about | {"columns": {c: str(t) for c, t in zip(df.columns, df.dtypes)},
                         "files": {paths[k].name: _digest(b) for k, b in blobs.items()}}
        blobs["about"] = (json.dumps(about, indent=1) + "\n").encode()
        for key, blob in blobs.items():  # the record last: it names the others
            atomic_write(paths[key], blob)
        sync_folder(root.parent)  # the renames into place kept before anything is removed
        disk = _read_back(paths, blobs)
        for other in there:
            if other.path != paths["archive"]:  # the archive of the other format: the new one holds all it held
                other.path.unlink()
                sync_folder(root.parent)
        if remove:
            remove_folder(root, archive_from_bytes(paths["archive"], disk["archive"]), locks)
    return about


def write_csv(root) -> pathlib.Path:
    """<root>.csv.gz written beside a packed root from its table <root>.parquet (read as
    load_runs reads it: checked against <root>.meta.json first), the same bytes `pack(csv=True)`
    writes for those rows; read back from disk and checked. Not recorded in <root>.meta.json (a
    copy made on demand: the table is the root's data). -> its path. Raises NotPackable (no table
    beside the root), Damaged (the table is not the one its record names), OSError."""
    root = pathlib.Path(root)
    check_root_name(root)
    paths = outputs(root)
    if not paths["parquet"].is_file():
        raise NotPackable(f"{root}: no table {paths['parquet'].name} beside it to write the CSV of "
                          f"(a folder of runs: python sweeps/pack.py {root} --csv packs it with its CSV)")
    blob = csv_gz_bytes(read_table(paths["parquet"]))
    atomic_write(paths["csv"], blob)
    sync_folder(root.parent)
    _read_back({"csv": paths["csv"]}, {"csv": blob})
    return paths["csv"]


def _removable(root: pathlib.Path, archive: Archive) -> None:
    """Every folder of root can have its entries removed (written and searched). Raises
    Unwritable, the folder kept whole, naming the first that cannot."""
    for here, _, _ in os.walk(root, onerror=_raise):
        if not os.access(here, os.W_OK | os.X_OK):
            raise Unwritable(f"{here} is read-only (or not this user's): {root} is kept whole beside its archive {archive.path}; "
                             "make it writable and pack again with --remove")


def _in_archive(folder: pathlib.Path, archive: Archive, locks: _Locks, kept: str) -> None:
    """Every file and folder under `folder` is in the archive as it is (byte for byte), but the
    run locks and owner records whose lock `locks` holds. Raises NotPackable naming the first that
    is not (`kept`: what becomes of the folder, for the message)."""
    for here, dirs, names in os.walk(folder, onerror=_raise):
        base = pathlib.Path(here)
        for d in dirs:
            if (base / d).relative_to(folder).as_posix() not in archive.dirs or (base / d).is_symlink():
                raise NotPackable(f"{base / d} appeared after the packing, and {archive.path} does not hold it: {kept}")
        for n in names:
            rel = (base / n).relative_to(folder).as_posix()
            if _RUN_SIDE_FILE.match(n) and locks.held(rel):
                continue
            try:
                same = rel in archive.files and read_regular(base / n) == archive.read(rel)
            except OSError:
                same = False
            if not same:
                raise NotPackable(f"{base / n} is not in {archive.path} as it is (it appeared or changed after the packing): {kept}")


def _delete(folder: pathlib.Path, root: pathlib.Path, archive: Archive) -> None:
    """Delete a folder that `_in_archive` found in the archive, bottom up. Raises Unwritable
    where an entry cannot be deleted (what is left is in the archive; the next pack --remove
    finishes it)."""
    try:
        for here, dirs, names in os.walk(folder, topdown=False, onerror=_raise):
            for n in names:
                os.unlink(os.path.join(here, n))
            for d in dirs:
                os.rmdir(os.path.join(here, d))
        os.rmdir(folder)
    except OSError as e:
        raise Unwritable(f"could not remove {getattr(e, 'filename', None) or folder} ({e.strerror or e}); {archive.path} holds "
                         f"all of {root}: run python sweeps/pack.py {root} --remove again to finish") from None
    sync_folder(folder.parent)


def remove_folder(root: pathlib.Path, archive: Archive, locks: _Locks) -> None:
    """Remove a root's folder that `archive` (read back from disk) holds, its runs' locks held
    (module docstring): checked removable, renamed to <root>.removing in one step, every entry
    found in the archive (else renamed back), deleted. Raises Unwritable, NotPackable."""
    _removable(root, archive)
    removing = removing_folder(root)
    os.rename(root, removing)  # from here on the archive is the root's only reading
    sync_folder(root.parent)
    try:
        _in_archive(removing, archive, locks, f"{root} is kept as it was (pack again)")
    except BaseException:
        if not os.path.lexists(root):
            os.rename(removing, root)
            sync_folder(root.parent)
        raise
    _delete(removing, root, archive)


def finish_removal(root: pathlib.Path) -> dict:
    """Finish the removal a kill interrupted: <root>.removing deleted once each of its files is
    found in the one archive of the root, as it is (a file it does not hold keeps the folder).
    -> <root>.meta.json's contents with "finished": the archive. Raises NotPackable, Busy,
    Unwritable."""
    removing = removing_folder(root)
    found = archives_beside(root)
    if len(found) != 1:
        raise NotPackable(f"{removing} is what an interrupted pack --remove left, but {'no archive' if not found else 'two archives'} "
                          f"of {root} {'is' if not found else 'are'} beside it: it is kept; rename it back to {root}, then pack")
    archive = open_archive(found[0])
    with _Locks(removing) as locks:
        locks.take(s for s in scan(removing).side if s.endswith(".lock"))
        _in_archive(removing, archive, locks, f"{removing} is kept as it is")
        _delete(removing, root, archive)
    try:
        about = json.loads(read_regular(outputs(root)["about"], 2**24))
    except (OSError, ValueError):
        about = {}
    return (about if isinstance(about, dict) else {}) | {"finished": str(found[0])}


def roots_under(results) -> list[pathlib.Path]:
    """The roots of runs directly under a results folder (folders holding <task>/<label>/seed<k> run
    folders), and those whose removal a kill interrupted (<root>.removing, the root not there)."""
    results = pathlib.Path(results)
    roots = []
    for d in sorted(results.iterdir()):
        if not d.is_dir() or d.is_symlink():
            continue
        if d.name.endswith(REMOVING):
            if not os.path.lexists(d.with_name(d.name[: -len(REMOVING)])):
                roots.append(d.with_name(d.name[: -len(REMOVING)]))
        elif any(is_run_folder(s) for s in d.glob("*/*/seed*")):
            roots.append(d)
    return sorted(roots)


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
