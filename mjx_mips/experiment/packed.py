"""A results root packed into one archive, read wherever its folder is read.

    results/cpu_runs/          a root: <task>/<label>/seed<k>/ run folders (and multirun.yaml, logs)
    results/cpu_runs.zip       the same root, packed (`python sweeps/pack.py results/cpu_runs`)

A packed root is named by either of two names: the folder it was packed from, which is no longer
on disk (results/cpu_runs, results/cpu_runs/viapoint/mi_em/seed0: the archive beside where the
folder was stands for it), or the archive itself (results/cpu_runs.zip,
results/cpu_runs.zip/viapoint/mi_em/seed0, as zipimport names a module inside a zip). A
folder on disk comes first: an archive stands only for a folder that is not there (load_runs
warns of an archive beside a folder it reads), and a folder no longer on disk has one archive
(two, `r.zip` and `r.tar.xz`, are refused: which one holds the root cannot be told). A run of a
packed root lies at <task>/<label>/seed<k> inside it, as in a folder (`store.read_run`): an
archive of a task's folder, `root/viapoint.zip`, stands for no run. `locate(path)`
makes that choice and returns a `pathlib.Path` or a `PackedPath`, the pathlib methods the readers
use (/, name, parent, exists, is_dir, is_file, iterdir, glob) over the archive's members;
`files.read_regular` reads a member as it reads a file. So `store.read_run`, and through it
`load_run`, `load_runs` and every study command, reads a packed run with every check it makes of
a folder, and refuses a damaged one with the same line, the file named `<archive>/<member>`.

The archive holds every regular file and every folder (empty ones too) of the root under one top
folder, the root's name (`unzip cpu_runs.zip` or `tar -xJf cpu_runs.tar.xz` in results/ gives the
folder back), sorted, with one fixed time and mode: packing the same folder twice gives the same
bytes (`archive_bytes`). Two formats (FORMATS), both read whatever the packer chose. zip, the
default, loads fastest: each member is compressed alone and read from the file when asked for,
so one run is read without the rest; a tar.xz is 2.2 to 2.3 times smaller (compressed as one
stream) but decompressed whole when opened, and held. Measured on results/ (2026-12-22, 2 cores
with a study running beside): cpu_runs (325 runs) 2.57 MB as zip, 1.12 MB as tar.xz, opened in
0.02 s and 0.28 s, load_runs 7.5 s and 8.3 s (the folder: 7.9 s), one run's load_run 0.04 s and
0.30 s; cpu_mi_switch_runs (180 runs, 27 MB) 8.2 MB and 4.6 MB, opened in 0.02 s and 0.74 s,
load_runs 5.8 s and 6.6 s (the folder: 5.9 s).

Every reader is bounded: no member larger than a run's largest file (files.MAX_FILE_BYTES), at
most MAX_PACKED_BYTES decompressed in all and MAX_MEMBERS members, each told by the member's
header before its data is decompressed (a tar.xz is decompressed through a reader that stops one
byte past the bound), and the archive file itself is never read whole into memory. An archive is
foreign, and refused whole in one line, if a member's name leaves the top folder (absolute, '..',
an empty part) or could be misread (a backslash, a control character: `name_problem`), is not
under the one top folder, appears twice or both as a file and a folder, or a bound is passed; a
member that is not a regular file (a link, a device) stays in the listing but is never read, as a
pipe in a run folder is not (a zip member whose mode has no file-type bits, as
`zipfile.writestr` writes them, is a regular file); a member that does not decompress (its CRC
fails) is a damaged file.
"""
from __future__ import annotations

import errno
import fnmatch
import io
import lzma
import os
import pathlib
import stat
import tarfile
import weakref
import zipfile
import zlib

from mjx_mips.experiment.errors import Damaged, NotARun
from mjx_mips.experiment.files import MAX_FILE_BYTES, open_regular

FORMATS = (".zip", ".tar.xz")  # what a packed root's archive is named with; DEFAULT_FORMAT: what pack writes
DEFAULT_FORMAT = ".zip"
# The most a packed root may hold, decompressed, and the most members: far beyond any study's
# (the largest in results/ is 27 MB in 2300 files), so that an archive that claims more is refused
# before the memory or the time runs out. A tar.xz is decompressed whole when opened and its
# members held (a compressed stream has no random access), so this is also the most memory one
# takes; a zip is read from its file member by member. No member is larger than a run folder's
# largest file (files.MAX_FILE_BYTES): its header says so before its data is decompressed.
MAX_PACKED_BYTES = 2**30
MAX_MEMBERS = 2**16
PACKED_TIME = 315532800  # 1980-01-01 00:00 UTC, every member's time: zip's earliest, and no clone's checkout time
_OPEN: dict[tuple, "Archive"] = {}  # archives opened in this process, by file identity (a few: a tar.xz is held in memory)
_KEEP_OPEN = 4


class Archive:
    """One packed root, opened. path: the archive file as named. top: the folder its members lie
    under. files: member -> size in bytes, for each regular file (names relative to top, '/'
    separated); foreign: member -> what it is, for each link or device (listed, never read); dirs:
    every folder that holds a member or is one ("" the root)."""

    def __init__(self, path: pathlib.Path, top: str, files: dict[str, int], foreign: dict[str, str], dirs: set[str], read):
        self.path, self.top, self.files, self.foreign, self.dirs = path, top, files, foreign, frozenset(dirs)
        self._read = read  # member -> its bytes; raises OSError where it does not decompress

    @property
    def root(self) -> "PackedPath":
        return PackedPath(self, "")

    def read(self, member: str) -> bytes:
        return self._read(member)

    def named(self, path: pathlib.Path) -> "Archive":
        """The same archive under the name a caller gave it (its messages name the file so)."""
        return self if self.path == path else Archive(path, self.top, self.files, self.foreign, set(self.dirs), self._read)


def _foreign(path, why: str) -> Damaged:
    return Damaged(f"{path} is not an archive of a results root ({why}); pack the root's folder with python sweeps/pack.py")


def name_problem(name: str) -> str | None:
    """Why `name` (a path relative to a root, '/' separated) cannot be an archive member that
    every reader and unpacker takes as it is, or None: absolute, '.', '..' or an empty part (it
    would leave its top folder), a backslash (a folder separator to some unpackers) or a control
    character (a newline would cut the one line naming it)."""
    if name.startswith("/") or any(p in ("", ".", "..") for p in name.split("/")):
        return "is not a relative path inside the archive"
    if "\\" in name:
        return "holds a backslash, a folder separator to some unpackers"
    if not name.isprintable():
        return "holds a control character (a tab, a newline, ...)"
    return None


def _checked_name(path, name: str) -> list[str]:
    """A member's name as its parts, refused (a foreign archive) where `name_problem` finds one."""
    why = name_problem(name)
    if why is not None:
        raise _foreign(path, f"its member {name!r} {why}")
    return name.split("/")


def _index(path, entries) -> tuple[str, dict[str, int], dict[str, str], set[str]]:
    """(top, files, foreign, dirs) of entries: (name, kind, size) with kind "file", "dir" or what
    else it is. Refused whole (Damaged): a name leaving the top folder, two top folders, a member
    twice or both a file and a folder, more than MAX_MEMBERS members, a member larger than
    MAX_FILE_BYTES or more than MAX_PACKED_BYTES in all."""
    top, files, foreign, dirs, total = None, {}, {}, {""}, 0
    for count, (name, kind, size) in enumerate(entries, 1):
        if count > MAX_MEMBERS:
            raise _foreign(path, f"it holds more than {MAX_MEMBERS} members")
        parts = _checked_name(path, name.rstrip("/") if kind == "dir" else name)
        if top is None:
            top = parts[0]
        if parts[0] != top:
            raise _foreign(path, f"its members lie under both {top}/ and {parts[0]}/, not under one folder")
        rel = "/".join(parts[1:])
        if kind == "dir":
            if rel in files or rel in foreign:
                raise _foreign(path, f"it holds {name!r} twice")
            dirs.add(rel)
            continue
        if not rel:
            raise _foreign(path, f"its member {name!r} is not inside its top folder")
        if rel in files or rel in foreign or rel in dirs:
            raise _foreign(path, f"it holds {name!r} twice")
        if size > MAX_FILE_BYTES:
            raise _foreign(path, f"its member {name!r} holds {size} bytes, more than any run's file ({MAX_FILE_BYTES})")
        total += size
        if total > MAX_PACKED_BYTES:
            raise _foreign(path, f"its members hold more than {MAX_PACKED_BYTES} bytes")
        if kind == "file":
            files[rel] = size
        else:
            foreign[rel] = kind
        dirs.update("/".join(parts[1:i]) for i in range(1, len(parts)))
    if top is None:
        raise _foreign(path, "it holds no member")
    both = sorted((set(files) | set(foreign)) & dirs)
    if both:
        raise _foreign(path, f"it holds {top}/{both[0]!s} both as a file and as a folder")
    return top, files, foreign, dirs


def _what(mode: int) -> str:
    """What a member whose file type is `mode` is, in words."""
    for test, words in ((stat.S_ISLNK, "a symbolic link"), (stat.S_ISCHR, "a device"), (stat.S_ISBLK, "a device"),
                        (stat.S_ISFIFO, "a named pipe"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return words
    return "not a regular file"


def _zip_kind(info: zipfile.ZipInfo) -> str:
    """"dir", "file" or what else a zip member is, from its name and its Unix mode (the high
    half of external_attr). A mode without file-type bits is a file: zipfile.writestr(name, data)
    writes 0o600 alone, and a packer that is not on Unix writes no mode at all."""
    mode = info.external_attr >> 16
    if info.is_dir() or stat.S_ISDIR(mode):
        return "dir"
    return "file" if stat.S_IFMT(mode) in (0, stat.S_IFREG) else _what(mode)


def _open_zip(path, fileobj) -> Archive:
    """A zip archive, its members read from fileobj when asked: the file stays open while the
    archive is in use, and is closed once nothing holds it (the finalizer of its ZipFile, which
    every copy of the Archive shares)."""
    z = zipfile.ZipFile(fileobj)
    weakref.finalize(z, fileobj.close)
    entries, infos = [], {}
    for info in z.infolist():
        entries.append((info.filename, _zip_kind(info), info.file_size))
        infos[info.filename.rstrip("/") if _zip_kind(info) == "dir" else info.filename] = info
    top, files, foreign, dirs = _index(path, entries)

    def read(member: str) -> bytes:
        try:
            return z.read(infos[f"{top}/{member}"])
        except (zipfile.BadZipFile, zlib.error, lzma.LZMAError, EOFError, ValueError, OSError, RuntimeError, NotImplementedError) as e:
            raise OSError(f"its archive member does not decompress ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''})") from None

    return Archive(pathlib.Path(path), top, files, foreign, dirs, read)


class _TooLarge(Exception):
    """A decompressed stream ran past its bound (`_Bounded`)."""


class _Bounded:
    """A stream's reader that raises _TooLarge once more than `limit` bytes were read, asking its
    stream for at most one byte past it: a member or header that claims more is never allocated."""

    def __init__(self, stream, limit: int):
        self.stream, self.left = stream, limit

    def read(self, n: int = -1) -> bytes:
        n = self.left + 1 if n is None or n < 0 else min(n, self.left + 1)
        data = self.stream.read(n)
        self.left -= len(data)
        if self.left < 0:
            raise _TooLarge
        return data


def _decompressed(fileobj):
    """fileobj's tar stream: xz or gzip decompressed as its first bytes say, else as it is."""
    head = fileobj.read(6)
    fileobj.seek(0)
    if head.startswith(b"\xfd7zXZ\x00"):
        return lzma.LZMAFile(fileobj)
    if head.startswith(b"\x1f\x8b"):
        import gzip

        return gzip.GzipFile(fileobj=fileobj)
    return fileobj


def _open_tar(path, fileobj) -> Archive:
    """A tar archive (xz, gzip or none), read in one pass (a compressed stream has no random
    access) through `_Bounded`, so that at most MAX_PACKED_BYTES plus the members' headers are
    decompressed; each member's size is checked from its header (`_index`) before its data is read."""
    entries, contents = [], {}

    def members(t):
        for m in t:
            kind = "dir" if m.isdir() else "file" if m.isreg() else \
                "a symbolic link" if m.issym() else "a hard link" if m.islnk() else "a device" if m.isdev() else "not a regular file"
            entries.append((m.name, kind, m.size if m.isreg() else 0))
            yield entries[-1]  # checked (size, total, count) before the data is read
            if m.isreg():
                contents[m.name] = t.extractfile(m).read()

    stream = _Bounded(_decompressed(fileobj), MAX_PACKED_BYTES + 512 * (MAX_MEMBERS + 2))  # the data, and a header a member
    try:
        with tarfile.open(fileobj=stream, mode="r|") as t:
            top, files, foreign, dirs = _index(path, members(t))
    except _TooLarge:
        raise _foreign(path, f"it decompresses to more than its members' {MAX_PACKED_BYTES} bytes and their headers") from None
    return Archive(pathlib.Path(path), top, files, foreign, dirs, lambda member: contents[f"{top}/{member}"])


def format_of(path) -> str | None:
    """The archive format a file name says (one of FORMATS), or None."""
    return next((f for f in FORMATS if str(path).endswith(f)), None)


def _opened(path, fileobj) -> Archive:
    """The Archive of an archive's file object (path: its name, for messages and the format).
    Raises Damaged (one line) for an archive that does not read or is foreign."""
    opener = _open_zip if format_of(path) == ".zip" else _open_tar
    try:
        return opener(path, fileobj)
    except Damaged:
        raise
    except (tarfile.TarError, zipfile.BadZipFile, lzma.LZMAError, zlib.error, EOFError, OSError, ValueError, KeyError,
            RuntimeError) as e:
        first = str(e).splitlines()[0] if str(e) else ""
        raise Damaged(f"{path} is damaged ({type(e).__name__}{': ' + first if first else ''}): none of its runs can be read; "
                      "restore it, or pack its folder again") from None


def archive_from_bytes(path, data: bytes) -> Archive:
    """The Archive of an archive file's bytes (path: its name, for messages and the format).
    Raises Damaged (one line) for an archive that does not read or is foreign."""
    return _opened(path, io.BytesIO(data))


def open_archive(path) -> Archive:
    """The Archive of an archive file, opened once per process while the file is unchanged (the
    last few are kept: load_runs reads every run of one). A zip is read from its file when a
    member is asked for, a tar.xz decompressed once, bounded (`_open_tar`). Raises Damaged."""
    path = pathlib.Path(path)
    try:
        st = os.stat(path)
        key = (os.path.realpath(path), st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)
        if key in _OPEN:
            found = _OPEN.pop(key)
            _OPEN[key] = found  # the most recently used last
            return found.named(path)
        f, _ = open_regular(path)
    except OSError as e:
        raise Damaged(f"{path} cannot be read ({e.strerror or e})") from None
    try:
        archive = _opened(path, f)
    except BaseException:
        f.close()
        raise
    if format_of(path) != ".zip":
        f.close()  # a tar's members are held: its file is not read again
    _OPEN[key] = archive
    while len(_OPEN) > _KEEP_OPEN:
        _OPEN.pop(next(iter(_OPEN)))
    return archive


class PackedPath:
    """A path inside a packed root (member "" is the root itself), with the pathlib methods the
    readers of run folders use. It has no os.fspath on purpose: a function of the os module would
    look for it on disk. Its str is `<archive>/<member>`."""

    __slots__ = ("archive", "member")

    def __init__(self, archive: Archive, member: str = ""):
        self.archive, self.member = archive, member

    def __str__(self) -> str:
        return f"{self.archive.path}/{self.member}" if self.member else str(self.archive.path)

    def __repr__(self) -> str:
        return f"PackedPath({str(self)!r})"

    def _key(self):
        # part by part, as pathlib orders paths ("mi_em/seed0" before "mi_em-weighted/seed0"), so
        # that sorted() walks a packed root in its folder's order
        return (str(self.archive.path), tuple(self.member.split("/")) if self.member else ())

    def __eq__(self, other) -> bool:
        return isinstance(other, PackedPath) and self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    def __lt__(self, other: "PackedPath") -> bool:
        return self._key() < other._key()

    def __truediv__(self, other) -> "PackedPath":
        parts = [p for p in self.member.split("/") if p]
        for p in str(other).split("/"):
            if p == "..":
                if not parts:
                    raise ValueError(f"{self}/{other} leaves its packed root")
                parts.pop()
            elif p not in ("", "."):
                parts.append(p)
        return PackedPath(self.archive, "/".join(parts))

    def joinpath(self, *others) -> "PackedPath":
        path = self
        for o in others:
            path = path / o
        return path

    @property
    def name(self) -> str:
        return self.member.rpartition("/")[2] if self.member else self.archive.path.name

    @property
    def stem(self) -> str:
        return pathlib.PurePosixPath(self.name).stem

    @property
    def suffix(self) -> str:
        return pathlib.PurePosixPath(self.name).suffix

    @property
    def parent(self):
        """The folder above: a PackedPath, or for the root the real folder that holds the archive."""
        if not self.member:
            return self.archive.path.parent
        return PackedPath(self.archive, self.member.rpartition("/")[0])

    def exists(self) -> bool:
        return self.member in self.archive.files or self.member in self.archive.dirs or self.member in self.archive.foreign

    def is_dir(self) -> bool:
        return self.member in self.archive.dirs

    def is_file(self) -> bool:
        return self.member in self.archive.files

    def is_symlink(self) -> bool:
        return self.archive.foreign.get(self.member) == "a symbolic link"

    def iterdir(self):
        """Its members one level down, sorted. Raises NotADirectoryError where it is no folder."""
        if not self.is_dir():
            raise NotADirectoryError(errno.ENOTDIR, "not a folder", str(self))
        prefix = f"{self.member}/" if self.member else ""
        names = {m[len(prefix):].partition("/")[0] for group in (self.archive.files, self.archive.foreign, self.archive.dirs)
                 for m in group if m.startswith(prefix) and m != self.member and m[len(prefix):]}
        return iter([PackedPath(self.archive, prefix + n) for n in sorted(names)])

    def glob(self, pattern: str):
        """Its members matching a relative pattern, one fnmatch pattern per part ("*/*/*",
        "seed*", "it*.npz"; no "**"), sorted."""
        if "**" in pattern:
            raise ValueError(f"{pattern!r}: a packed root is globbed part by part, without '**'")
        found = [self]
        for part in (p for p in pattern.split("/") if p):
            found = [c for f in found if f.is_dir() for c in f.iterdir() if fnmatch.fnmatchcase(c.name, part)]
        return iter(sorted(found))

    def read_limited(self, limit: int = MAX_FILE_BYTES) -> bytes:
        """The member's bytes, as files.read_regular reads a file: a regular file of at most
        `limit` bytes, else OSError (one line)."""
        if self.member in self.archive.foreign:
            raise OSError(f"not a regular file ({self.archive.foreign[self.member]} in an archive is never read)")
        if self.member not in self.archive.files:
            raise FileNotFoundError(errno.ENOENT, "no such member", str(self))
        if self.archive.files[self.member] > limit:
            raise OSError(f"larger than {limit} bytes, more than a file of its kind holds")
        return self.archive.read(self.member)

    def read_bytes(self) -> bytes:
        return self.read_limited()

    def read_text(self, encoding: str = "utf-8") -> str:
        return self.read_limited().decode(encoding)


def is_archive(path) -> bool:
    """A regular file (links followed) named as a packed root's archive is."""
    return format_of(path) is not None and os.path.isfile(path)


def archives_beside(folder) -> list[pathlib.Path]:
    """The archives <folder><format> beside a folder's path (whether or not the folder is on
    disk), one per format found."""
    folder = pathlib.Path(folder)
    if folder.name in ("", ".", ".."):
        return []
    return [folder.with_name(folder.name + fmt) for fmt in FORMATS if is_archive(folder.with_name(folder.name + fmt))]


def _standing_for(path) -> tuple[pathlib.Path, str] | None:
    """(archive, member) where path names a packed root or something inside one, without opening
    the archive; None where it is on disk (and not an archive) or nothing stands for it. Raises
    Damaged where a folder no longer on disk has two archives (a root has one: which holds it
    cannot be told)."""
    path = pathlib.Path(path)
    if os.path.lexists(path) and not is_archive(path):
        return None
    for up, above in enumerate((path, *path.parents)):
        rest = "/".join(path.parts[len(path.parts) - up:]) if up else ""
        if os.path.lexists(above):
            return (above, rest) if is_archive(above) else None  # a folder on the way: nothing packed
        found = archives_beside(above)
        if len(found) > 1:
            raise Damaged(f"{above} is packed twice, in {' and '.join(map(str, found))}: one of them is stale; keep the one "
                          f"{above.name}.meta.json names and move the other away")
        if found:
            return found[0], rest
    return None


def locate(path):
    """Where a root, a run folder or a run's file named `path` is: the path itself where it is on
    disk (and not an archive), else the member of the packed root that stands for it (the
    archive itself named, a path inside it, or a folder no longer on disk whose <folder><format>
    is beside it). -> pathlib.Path or PackedPath. Raises Damaged where that archive does not read
    (or two stand for the folder), NotARun where the path leaves the archive's root ('..')."""
    if isinstance(path, PackedPath):
        return path
    found = _standing_for(path)
    if found is None:
        return pathlib.Path(path)
    archive, member = found
    root = open_archive(archive).root
    try:
        return root / member
    except ValueError:
        raise NotARun(f"{path} is no path inside the packed root {archive}: its '..' leads above the archive's top folder") from None


def archive_of(path) -> pathlib.Path | None:
    """The archive that stands for path (a packed root, or a folder or file inside one), or None:
    where nothing can be written, since the folder is not there (sweeps/run.py's out=)."""
    found = _standing_for(path)
    return None if found is None else found[0]


def unpack_line(archive: pathlib.Path) -> str:
    """The command that gives an archive's folder back, in words: "unzip r.zip in results"."""
    return f"{'unzip' if archive.name.endswith('.zip') else 'tar -xf'} {archive.name} in {archive.parent}"


# --------------------------------------------------------------------------- writing


def archive_bytes(top: str, members: list[tuple[str, bytes]], fmt: str = DEFAULT_FORMAT, folders=()) -> bytes:
    """The archive of members (name relative to the root, '/' separated; bytes) and of `folders`
    (names likewise: the empty ones are kept too) under the folder `top`, in `fmt` (one of
    FORMATS): sorted, each folder an entry of its own, every time PACKED_TIME and every mode 0644
    (folders 0755), so that the same members give the same bytes."""
    if fmt not in FORMATS:
        raise ValueError(f"format {fmt!r}: choose one of {', '.join(FORMATS)}")
    names = sorted(n for n, _ in members)
    data = dict(members)
    dirs = sorted({"/".join(n.split("/")[:i]) for n in [*names, *folders] for i in range(1, n.count("/") + 1)} | set(folders))
    entries = sorted([(d, None) for d in ["", *dirs]] + [(n, data[n]) for n in names], key=lambda e: e[0])
    buf = io.BytesIO()
    if fmt == ".zip":
        stamp = (1980, 1, 1, 0, 0, 0)
        with zipfile.ZipFile(buf, "w") as z:
            for name, content in entries:
                full = f"{top}/{name}" if name else top
                info = zipfile.ZipInfo(full + "/" if content is None else full, stamp)
                info.create_system = 3  # Unix: the mode below is read back
                info.external_attr = ((stat.S_IFDIR | 0o755) if content is None else (stat.S_IFREG | 0o644)) << 16
                info.compress_type = zipfile.ZIP_STORED if content is None else zipfile.ZIP_DEFLATED
                z.writestr(info, b"" if content is None else content, compresslevel=9)
    else:
        with tarfile.open(fileobj=buf, mode="w:xz", format=tarfile.PAX_FORMAT, preset=6) as t:
            for name, content in entries:
                info = tarfile.TarInfo(f"{top}/{name}" if name else top)
                info.mtime, info.uid, info.gid, info.uname, info.gname = PACKED_TIME, 0, 0, "", ""
                if content is None:
                    info.type, info.mode = tarfile.DIRTYPE, 0o755
                    t.addfile(info)
                else:
                    info.mode, info.size = 0o644, len(content)
                    t.addfile(info, io.BytesIO(content))
    return buf.getvalue()
