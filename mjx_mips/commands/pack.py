"""Pack a results root: its runs as one table (Parquet; CSV.gz on demand), its folders as one archive.

    python sweeps/pack.py results/cpu_runs                # cpu_runs.zip, .parquet, .meta.json beside it
    python sweeps/pack.py results/cpu_runs --remove       # and the folder removed once the archive holds it
    python sweeps/pack.py --all results --remove          # every root of results/, then which pages name which
    python sweeps/pack.py results/cpu_runs --csv          # cpu_runs.csv.gz too; of a packed root, from its table

Beside each root <root>/ it writes <root>.zip (or .tar.xz, --format) holding every file and
folder of the root, <root>.parquet holding the DataFrame `load_runs(root)` returns (one row per
run and iteration, the settings as columns), and <root>.meta.json saying how
they were made (this command, the date, the card the runs ran on, the columns, each file's
sha256, which load_runs checks the table against); the Parquet file carries the same in its
metadata. --csv writes the same rows as text too, <root>.csv.gz (a spreadsheet, R's read.csv;
recorded in the .meta.json when packed with the folder; a CSV already beside a root is written
again whenever it is packed, so it never goes stale); of a root already packed (its folder gone,
its table beside it) it writes only that CSV, from the table, checked against its record first.
One table per root is what results/ commits: the CSV is a copy, made when a reader wants it.
Every run's lock is held while it packs. Everything is checked before it is written: a
damaged run refuses the packing, the archive must hold every file as it is and read, through
load_runs, as the same DataFrame as the folder, and so must the table; an archive already beside
the root must hold nothing the folder lacks. What is written is read back from disk, and the
archive of the other format, if one was there, removed: a root has one archive. The archive is
then read wherever the folder was (`load_runs("results/cpu_runs")`, `--root results/cpu_runs` of
every study command: mjx_mips/experiment/packed.py), the table with
`load_runs("results/cpu_runs.parquet")` or any Parquet reader. --remove then removes the folder
so that a kill at any instant leaves it whole or the archive as its only reading (a
<root>.removing folder, which the same command run again finishes): each file found in the
archive as it was packed first (mjx_mips/experiment/packing.py). `unzip cpu_runs.zip` in results/
gives the folder back. zip loads fastest, tar.xz is 2.2 times smaller (mjx_mips/experiment/packed.py
has the measurements).

--all packs every folder directly under the given one that holds run folders, then prints, for
every Markdown page there, the tables of the roots it names (the text a page needs to say which
table it reads), and the size and file count of the folder.

Exit status: 0 packed, 2 bad input (an option, not a root of runs, a root named '.' or '..' or with
a control character, a link in it, a name an archive cannot hold, a file that cannot be read,
what a killed run left, an archive beside it holding runs the folder lacks), 4 a run of it is
being written, 5 a run of it (or an archive beside it) is damaged, 6 a file could not be written
or the folder could not be removed (it is kept whole, or what is left of it is in the archive and
the same command finishes it), 130 interrupted (Ctrl-C or SIGTERM, at any instant: one line; run
the command again to resume).
"""
from __future__ import annotations

import os
import pathlib
import shlex
import sys

from mjx_mips.commands.common import CANNOT_WRITE, Parser, Refused, in_path, one_line_refusals
from mjx_mips.experiment import interrupts


def _size(data_bytes: int) -> str:
    return f"{data_bytes / 1e6:.2f} MB" if data_bytes >= 10**5 else f"{data_bytes / 1e3:.1f} kB"


def _line(root: pathlib.Path, about: dict, removed: bool) -> str:
    if "finished" in about:
        return f"packed {root}: its folder's removal, interrupted before, finished ({about['finished']} holds it)"
    files = ", ".join(f"{name} ({_size(f['bytes'])})" for name, f in about["files"].items())
    return (f"packed {root}: {about['runs']} runs, {about['rows']} rows ({about['card']}) -> {files}, "
            f"{root.name}.meta.json{'; the folder removed' if removed else ''}")


def _tree_size(folder: pathlib.Path) -> tuple[int, int]:
    """(bytes, files) under a folder, links not followed."""
    total = count = 0
    for here, _, names in os.walk(folder):
        for n in names:
            st = os.lstat(os.path.join(here, n))
            total, count = total + st.st_size, count + 1
    return total, count


@one_line_refusals
def main(argv=None) -> int:
    p = Parser(description=__doc__.splitlines()[0])
    p.add_argument("roots", type=in_path, nargs="*", help="results roots that sweeps/run.py wrote (out=)")
    p.add_argument("--all", type=in_path, metavar="FOLDER", help="pack every root of runs directly under FOLDER (e.g. results)")
    p.add_argument("--format", choices=["zip", "tar.xz"], default="zip",
                   help="the archive's format: zip (the default) loads fastest, tar.xz is 2.2 times smaller")
    p.add_argument("--remove", action="store_true", help="remove each root's folder once its archive and table are written")
    p.add_argument("--csv", action="store_true",
                   help="write <root>.csv.gz too (the table as text); of a packed root, from its table alone")
    a = p.parse(argv)
    if bool(a.roots) == bool(a.all):
        raise Refused("name the roots to pack, or --all FOLDER, not both" if a.roots else "name the roots to pack, or --all FOLDER")
    from mjx_mips.experiment.packing import outputs, pack, packed_roots, pages_naming, removing_folder, roots_under, write_csv

    interrupts.check()  # a signal recorded during a lazy import: stop before reading anything
    command = "python sweeps/pack.py " + shlex.join(sys.argv[1:] if argv is None else [str(x) for x in argv])
    if a.all:
        folder = pathlib.Path(a.all)
        if not folder.is_dir():
            raise Refused(f"--all {a.all}: not a folder")
        roots = roots_under(folder)
        if not roots and not packed_roots(folder):
            raise Refused(f"--all {a.all}: no folder of runs (<root>/<task>/<label>/seed<k>/) directly under it")
        if a.csv:  # the roots packed already there, their CSV from their table
            roots += [folder / n for n in packed_roots(folder) if not os.path.lexists(folder / n)]
    else:
        roots = [pathlib.Path(r) for r in a.roots]
    for root in roots:
        table_only = (a.csv and not os.path.lexists(root) and not os.path.lexists(removing_folder(root))
                      and outputs(root)["parquet"].is_file())
        try:
            if table_only:
                csv = write_csv(root)
                print(f"wrote {csv} ({_size(csv.stat().st_size)}): the rows of {csv.name[: -len('.csv.gz')]}.parquet as text", flush=True)
                interrupts.check()
                continue
            about = pack(root, "." + a.format, command, remove=a.remove, csv=a.csv)
        except OSError as e:
            raise Refused(f"cannot write {getattr(e, 'filename', None) or root} ({e.strerror or e}): {root} is kept", CANNOT_WRITE) from None
        print(_line(root, about, a.remove), flush=True)
        interrupts.check()
    if a.all:
        names = packed_roots(folder)
        print(f"\npages under {folder} and the tables of the roots they name:")
        for page, named in pages_naming(folder, names).items():
            print(f"- {page}: {', '.join(f'{n}.parquet' for n in named)}")
        size, count = _tree_size(folder)
        print(f"\n{folder}: {_size(size)} in {count} files")
    return 0
