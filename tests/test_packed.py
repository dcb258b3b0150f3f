"""A results root packed (issue 39): its runs as one table (Parquet, CSV.gz), its folders as one
archive, read wherever the folder was read (load_runs, load_run, read_run, the study commands),
with the same one-line refusals for what is damaged or foreign; and the pack command's own
refusals. The runs are made by the command line on the fake search (tests/_fake_search.py): what
is packed does not depend on what the phases compute. The references are independent of the
reader under test: the folder as load_runs reads it, the archive as the standard library extracts
it, the CSV as pandas.read_csv parses it."""
import gzip
import io
import json
import os
import pathlib
import shutil
import subprocess
import sys
import tarfile
import tempfile
import warnings
import zipfile

import numpy as np
import pandas as pd
import pytest
import yaml

from _fake_search import cli_run
from mjx_mips.commands import pack as pack_command
from mjx_mips.commands import tabulate
from mjx_mips.experiment import packed
from mjx_mips.experiment.packing import NotPackable, outputs, pack
from mjx_mips.experiment.results import load_run, load_runs
from mjx_mips.experiment.store import Damaged, NotARun, read_run
from mjx_mips.experiment.tables import csv_gz_bytes, decoded, column_kind, parquet_bytes, table_from_bytes

FORMATS = [".tar.xz", ".zip"]


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """A root of finished runs: two labels of synthetic, two seeds each, one keeping its checkpoints;
    -> the root (copied by each test that packs it)."""
    import _fake_search
    from mjx_mips.experiment import cli

    mp = pytest.MonkeyPatch()
    _fake_search.patch(mp)
    root = tmp_path_factory.mktemp("made") / "study_runs"
    try:
        common = ["task=synthetic", "batch=8", "iterations=4", "checkpoint_every=2", "progress=false", f"out={root}"]
        assert cli.main(["-m", "seed=0,1", *common]) == 0
        assert cli.main(["method.epsilon=0.7", "label=eps07", "keep_checkpoints=true", *common]) == 0
    finally:
        mp.undo()
    return root


def _copy(made, tmp_path) -> pathlib.Path:
    root = tmp_path / "results" / made.name
    shutil.copytree(made, root)
    return root


def _files(root: pathlib.Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _extracted(archive: pathlib.Path, into: pathlib.Path) -> pathlib.Path:
    """The archive as the standard library extracts it (the reference for what it holds)."""
    if archive.name.endswith(".zip"):
        with zipfile.ZipFile(archive) as z:
            z.extractall(into)
    else:
        with tarfile.open(archive) as t:
            t.extractall(into, filter="data")
    (top,) = into.iterdir()
    return top


@pytest.mark.parametrize("fmt", FORMATS)
def test_a_packed_root_reads_as_its_folder_by_either_name(made, tmp_path, fmt):
    """The archive holds every file of the root byte for byte (extracted by the standard library)
    but the runs' empty lock files,
    load_runs reads the same DataFrame from it (rows, columns, dtypes) by the folder's name and by
    the archive's, and so does the Parquet table; load_run and read_run read each run as they
    did from the folder; the folder is removed."""
    root = _copy(made, tmp_path)
    before, folder_df = _files(root), load_runs(root)
    runs = {name: load_run(root / name) for name in ("synthetic/mi_em/seed0", "synthetic/eps07/seed0")}
    about = pack(root, fmt, command="python sweeps/pack.py x", remove=True)
    paths = outputs(root, fmt)
    assert not root.exists() and all(paths[k].is_file() for k in ("archive", "parquet", "about")) and not paths["csv"].exists()
    locks = [k for k in before if k.endswith(".lock")]  # seed<k>.lock: empty, held while a run is written; not packed
    assert len(locks) == 3 and _files(_extracted(paths["archive"], tmp_path / "x")) == {k: v for k, v in before.items() if k not in locks}
    assert "study_runs/synthetic/eps07/seed0/checkpoints/it00002.npz" in (
        zipfile.ZipFile(paths["archive"]).namelist() if fmt == ".zip" else tarfile.open(paths["archive"]).getnames())
    for name in (root, paths["archive"], str(root), paths["parquet"]):
        df = load_runs(name)
        assert list(df.columns) == list(folder_df.columns) and list(df.dtypes) == list(folder_df.dtypes)
        pd.testing.assert_frame_equal(df, folder_df, check_exact=True)
    for name, run in runs.items():
        for spelled in (root / name, f"{paths['archive']}/{name}"):
            again = load_run(spelled)
            assert again.iteration == run.iteration and again.config == run.config and again.summary == run.summary
            np.testing.assert_array_equal(again.promp.mu_w, run.promp.mu_w)
            pd.testing.assert_frame_equal(again.metrics, run.metrics, check_exact=True)
            assert str(again.folder) == f"{paths['archive']}/{name}"  # named in the archive, in messages too
    kept = read_run(root / "synthetic" / "eps07" / "seed0")
    assert kept.checkpoint.iteration == 4 and (packed.locate(root) / "synthetic/eps07/seed0/checkpoints").is_dir()
    assert about["runs"] == 3 and about["rows"] == 12 and about["card"] == "cpu (cpu)" and about["command"] == "python sweeps/pack.py x"
    meta = json.loads(paths["about"].read_text())
    assert meta["files"][paths["archive"].name]["bytes"] == paths["archive"].stat().st_size
    import hashlib

    assert all(hashlib.sha256((paths["archive"].parent / n).read_bytes()).hexdigest() == f["sha256"] for n, f in meta["files"].items())


@pytest.mark.parametrize("fmt", FORMATS)
def test_packing_the_same_folder_twice_gives_the_same_archive(made, tmp_path, fmt):
    """Sorted members, one time and one mode: the bytes do not depend on the clone's checkout."""
    one, two = _copy(made, tmp_path / "a"), _copy(made, tmp_path / "b")
    import os

    os.utime(two / "multirun.yaml", (1e9, 1e9))
    pack(one, fmt, csv=True)
    pack(two, fmt, csv=True)
    assert outputs(one, fmt)["archive"].read_bytes() == outputs(two, fmt)["archive"].read_bytes()
    assert outputs(one, fmt)["csv"].read_bytes() == outputs(two, fmt)["csv"].read_bytes()


def test_one_table_per_root_unless_the_csv_is_asked_for(made, tmp_path, capsys):
    """pack writes the Parquet table alone (no data twice in results/); --csv adds the CSV, and of
    a root already packed writes it from its table: the bytes packing with the folder writes,
    not recorded in the .meta.json; a CSV beside a root is written again when it is packed."""
    one, two = _copy(made, tmp_path / "a"), _copy(made, tmp_path / "b")
    pack(one, remove=True)
    assert not outputs(one)["csv"].exists()
    assert set(json.loads(outputs(one)["about"].read_text())["files"]) == {"study_runs.zip", "study_runs.parquet"}
    record = outputs(one)["about"].read_bytes()
    assert pack_command.main([str(one), "--csv"]) == 0
    assert capsys.readouterr().out.startswith(f"wrote {outputs(one)['csv']} (")
    pack(two, csv=True)
    assert outputs(one)["csv"].read_bytes() == outputs(two)["csv"].read_bytes()
    assert outputs(one)["about"].read_bytes() == record
    assert "study_runs.csv.gz" in json.loads(outputs(two)["about"].read_text())["files"]
    stale = _copy(made, tmp_path / "c")
    outputs(stale)["csv"].write_bytes(b"an older copy")
    pack(stale)
    assert outputs(stale)["csv"].read_bytes() == outputs(two)["csv"].read_bytes()
    assert pack_command.main([str(tmp_path / "nothing"), "--csv"]) == 2
    assert "is not a folder of runs" in capsys.readouterr().err


def test_the_csv_holds_the_same_numbers_as_pandas_reads_it(made, tmp_path):
    """pandas.read_csv of the CSV.gz (its own parse: the reference) gives every numeric column's
    values exactly (floats spelled as Python spells them) and the text columns as they are."""
    root = _copy(made, tmp_path)
    df = load_runs(root)
    pack(root, csv=True)
    csv = pd.read_csv(outputs(root)["csv"])
    assert list(csv.columns) == list(df.columns) and len(csv) == len(df)
    for c in df.columns:
        if df[c].dtype.kind in "if":
            np.testing.assert_array_equal(csv[c].to_numpy(), df[c].to_numpy(), err_msg=c)
    assert list(csv.task) == list(df.task) and list(csv.run_id) == list(df.run_id)


def _toy_root(tmp_path) -> pathlib.Path:
    """Hand-written runs whose settings differ: columns that hold NaN, None, booleans and lists."""
    root = tmp_path / "toy_runs"
    for seed, method in ((0, {"name": "a", "knots": [1, 2], "flag": True}), (1, {"name": "a", "chunky": None})):
        folder = root / "toy" / "a" / f"seed{seed}"
        folder.mkdir(parents=True)
        rows = [{"iteration": i, "r": [0.5, float("inf"), -0.0][i], "n": i, "note": "x" if seed else None} for i in range(3)]
        (folder / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
        (folder / "config.yaml").write_text(yaml.safe_dump({"task": "toy", "seed": seed, "method": method}))
    return root


def test_mixed_columns_come_back_value_for_value_and_dtype_for_dtype(tmp_path):
    df = load_runs(_toy_root(tmp_path))
    kinds = {c: column_kind(df[c]) for c in df.columns}
    assert kinds["method.knots"] == kinds["method.flag"] == kinds["method.chunky"] == kinds["note"] == "object-json"
    back = table_from_bytes(parquet_bytes(df, {"command": "test"}))
    pd.testing.assert_frame_equal(back, df, check_exact=True)
    assert back["method.knots"][0] == [1, 2] and back["method.chunky"][5] is None and np.isnan(back["method.chunky"][0])
    text = pd.read_csv(io.BytesIO(gzip.decompress(csv_gz_bytes(df))), keep_default_na=False, na_values=[""])
    pd.testing.assert_frame_equal(decoded(text, kinds), df, check_exact=True)


# ---- damaged and foreign archives: the folder's refusals ----------------------------------------


def _archive(tmp_path, root: pathlib.Path, fmt: str, edit=None) -> pathlib.Path:
    """root's files as an archive beside it, through archive_bytes (edit(files) changes them first)."""
    files = _files(root)
    if edit:
        edit(files)
    path = root.with_name(root.name + fmt)
    path.write_bytes(packed.archive_bytes(root.name, sorted(files.items()), fmt))
    return path


def _warned(root) -> list[str]:
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        load_runs(root)
    return [str(x.message) for x in w]


@pytest.mark.parametrize("fmt", FORMATS)
def test_a_damaged_member_is_refused_as_the_damaged_folder_is(made, tmp_path, fmt):
    """An edited row, a config.yaml of another run, a summary edited: load_runs skips the packed
    run with the warning it gives for the folder, the path named in the archive; load_run raises
    the same Damaged."""
    root = _copy(made, tmp_path)
    run = "synthetic/mi_em/seed1"

    def edit(files):
        lines = files[f"{run}/metrics.jsonl"].decode().splitlines(keepends=True)
        row = json.loads(lines[1]) | {"mean_reward": 1.0}
        files[f"{run}/metrics.jsonl"] = "".join([lines[0], json.dumps(row) + "\n", *lines[2:]]).encode()

    edit_on_disk = dict(_files(root))
    edit(edit_on_disk)
    (root / run / "metrics.jsonl").write_bytes(edit_on_disk[f"{run}/metrics.jsonl"])
    (loose,) = _warned(root)
    with pytest.raises(Damaged) as folder_error:
        load_run(root / run)
    archive = _archive(tmp_path, root, fmt)
    shutil.rmtree(root)
    (warning,) = _warned(archive)
    assert warning == loose.replace(str(root), str(archive)) and "\n" not in warning
    with pytest.raises(Damaged) as e:
        load_run(root / run)
    assert str(e.value) == str(folder_error.value).replace(str(root), str(archive))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the warning above, again
        assert len(load_runs(root)) == 8  # the other two runs


@pytest.mark.parametrize("fmt", FORMATS)
def test_a_link_in_an_archive_is_never_read(made, tmp_path, fmt):
    """A member that is a symbolic link where metrics.jsonl goes: refused as a pipe in its place is."""
    root = _copy(made, tmp_path)
    archive = _archive(tmp_path, root, fmt)
    shutil.rmtree(root)
    data = _with_link(archive, f"{root.name}/synthetic/mi_em/seed0/metrics.jsonl", "/etc/passwd", fmt)
    archive.write_bytes(data)
    packed._OPEN.clear()
    (warning,) = _warned(root)
    assert warning == (f"load_runs: skipped {archive}/synthetic/mi_em/seed0: {archive}/synthetic/mi_em/seed0/metrics.jsonl is "
                       "damaged (OSError: not a regular file (a symbolic link in an archive is never read)); "
                       "overwrite=true starts this run again")


def _with_link(archive: pathlib.Path, member: str, target: str, fmt: str) -> bytes:
    """The archive with `member` replaced by a symbolic link to target (the standard library's writers)."""
    buf = io.BytesIO()
    if fmt == ".zip":
        with zipfile.ZipFile(archive) as old, zipfile.ZipFile(buf, "w") as new:
            for info in old.infolist():
                if info.filename == member:
                    link = zipfile.ZipInfo(member)
                    link.create_system, link.external_attr = 3, (0o120777 << 16)
                    new.writestr(link, target)
                else:
                    new.writestr(info, old.read(info))
    else:
        with tarfile.open(archive) as old, tarfile.open(fileobj=buf, mode="w:xz") as new:
            for m in old:
                if m.name == member:
                    link = tarfile.TarInfo(member)
                    link.type, link.linkname = tarfile.SYMTYPE, target
                    new.addfile(link)
                else:
                    new.addfile(m, old.extractfile(m) if m.isreg() else None)
    return buf.getvalue()


def _raw(path: pathlib.Path, members: list[tuple[str, bytes]]) -> pathlib.Path:
    """An archive of members as named, by the standard library's writers (no check of the names)."""
    buf = io.BytesIO()
    if path.name.endswith(".zip"):
        with zipfile.ZipFile(buf, "w") as z:
            for name, data in members:
                z.writestr(zipfile.ZipInfo(name), data)
    else:
        with tarfile.open(fileobj=buf, mode="w:xz") as t:
            for name, data in members:
                info = tarfile.TarInfo(name)
                info.size = len(data)
                t.addfile(info, io.BytesIO(data))
    path.write_bytes(buf.getvalue())
    return path


CONFIG = ("r/x/y/seed0/config.yaml", b"task: x\n")


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("members, why", [
    ([CONFIG, ("r/../escape.txt", b"x")], "its member 'r/../escape.txt' is not a relative path inside the archive"),
    ([CONFIG, ("/etc/x", b"x")], "its member '/etc/x' is not a relative path inside the archive"),
    ([CONFIG, ("s/x/y/seed0/config.yaml", b"x")], "its members lie under both r/ and s/, not under one folder"),
    ([CONFIG, CONFIG], "it holds 'r/x/y/seed0/config.yaml' twice"),
    ([("r", b"x")], "its member 'r' is not inside its top folder"),
], ids=["dotdot", "absolute", "two-tops", "twice", "no-top"])
def test_a_foreign_archive_is_refused_whole_in_one_line(tmp_path, fmt, members, why):
    """A member whose name leaves the root, two top folders, a member twice: no run of it is read."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # zipfile's "Duplicate name": the point here
        path = _raw(tmp_path / f"r{fmt}", members)
    with pytest.raises(Damaged) as e:
        load_runs(path)
    assert str(e.value) == f"{path} is not an archive of a results root ({why}); pack the root's folder with python sweeps/pack.py"


@pytest.mark.parametrize("fmt", FORMATS)
def test_an_archive_that_does_not_decompress_is_one_line(made, tmp_path, fmt, capsys):
    """A truncated tar.xz (none of it reads) and a zip whose member fails its CRC (that member's
    run is damaged, the others load), through load_runs and through tabulate (status 5, one line)."""
    root = _copy(made, tmp_path)
    archive = _archive(tmp_path, root, fmt)
    shutil.rmtree(root)
    data = bytearray(archive.read_bytes())
    if fmt == ".tar.xz":
        archive.write_bytes(bytes(data[: len(data) // 2]))
        with pytest.raises(Damaged, match=f"^{archive} is damaged \\(.*\\): none of its runs can be read; restore it"):
            load_runs(root)
        assert tabulate.main(["--root", str(root), "--out", str(tmp_path / "t")]) == 5
        (line,) = capsys.readouterr().err.splitlines()
        assert line.startswith(f"error: {archive} is damaged (")
        return
    with zipfile.ZipFile(io.BytesIO(bytes(data))) as z:
        info = z.getinfo(f"{root.name}/synthetic/mi_em/seed0/metrics.jsonl")
    start = info.header_offset + 30 + len(info.filename.encode()) + len(info.extra)
    data[start + 5] ^= 0xFF  # one byte of its compressed data
    archive.write_bytes(bytes(data))
    (warning,) = _warned(root)
    assert warning.startswith(f"load_runs: skipped {archive}/synthetic/mi_em/seed0: {archive}/synthetic/mi_em/seed0/metrics.jsonl "
                              "is damaged (OSError: its archive member does not decompress (")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the warning above, again
        assert "\n" not in warning and len(load_runs(root)) == 8


# ---- what packing refuses ---------------------------------------------------------------------


def test_packing_refuses_what_it_cannot_pack_in_one_line_each(made, tmp_path, capsys):
    root = _copy(made, tmp_path)
    run = root / "synthetic" / "mi_em" / "seed0"

    def refused(status: int, text: str, argv=None) -> None:
        assert pack_command.main([str(root)] if argv is None else argv) == status
        (line,) = capsys.readouterr().err.splitlines()
        assert line.startswith("error: ") and text in line, line

    refused(2, "is not a folder of runs", [str(tmp_path / "nothing")])
    refused(2, "name the roots to pack, or --all FOLDER", [])
    refused(2, "is a run's folder (or inside one)", [str(run)])
    (run / "notes").symlink_to("/etc/hostname")
    refused(2, f"{run / 'notes'} is a symbolic link")
    (run / "notes").unlink()
    (run.with_name("seed0.partial")).mkdir()
    refused(2, "is left by a run that was stopped as it started or was replaced")
    run.with_name("seed0.partial").rmdir()
    (run / ".metrics.jsonl.tmp99999999").write_bytes(b"")
    refused(2, "is a temporary file a killed write left")
    (run / ".metrics.jsonl.tmp99999999").unlink()
    from filelock import FileLock

    with FileLock(str(run.with_name("seed0.lock"))):
        refused(4, f"{run} is being written by another process")
    config = yaml.safe_load((run / "config.yaml").read_text())
    (run / "config.yaml").write_text(yaml.safe_dump(config | {"seed": 5}, sort_keys=False))
    refused(5, "is not a loadable run")
    (run / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    assert not any(p.exists() for p in outputs(root).values())  # nothing written by any refusal
    assert pack_command.main([str(root), "--remove"]) == 0
    capsys.readouterr()
    refused(2, f"is packed already, in {outputs(root)['archive']}")


def test_the_folder_is_removed_only_as_it_was_packed(made, tmp_path):
    """A file changed or added after the archive was made: the folder is renamed back, whole."""
    from mjx_mips.experiment import packing

    root = _copy(made, tmp_path)
    contents = _files(root)
    archive = packed.archive_from_bytes(tmp_path / "x.zip", packed.archive_bytes(root.name, sorted(contents.items())))
    with packing._Locks(root) as locks:
        (root / "multirun.yaml").write_bytes(b"other")
        with pytest.raises(NotPackable, match="multirun.yaml is not in .* as it is .*: .* is kept as it was"):
            packing.remove_folder(root, archive, locks)
        assert _files(root) == dict(contents, **{"multirun.yaml": b"other"})
        (root / "multirun.yaml").write_bytes(contents["multirun.yaml"])
        (root / "synthetic" / "new.txt").write_text("mine")
        with pytest.raises(NotPackable, match="new.txt is not in .* as it is"):
            packing.remove_folder(root, archive, locks)
        assert (root / "synthetic" / "new.txt").read_text() == "mine" and not packing.removing_folder(root).exists()


def test_a_run_cannot_be_written_into_a_packed_root(made, tmp_path, capsys, fake):
    """out= a packed root: one line, status 2, before anything runs (the runs would start afresh
    beside the archive, which is never written); export's and render's default outputs, inside the
    run folder, are refused alike."""
    from mjx_mips.commands import export

    root = _copy(made, tmp_path)
    pack(root, remove=True)
    status, lines = cli_run(capsys, "task=synthetic", "batch=8", "iterations=4", "progress=false", f"out={root}")
    archive = outputs(root)["archive"]
    assert status == 2 and lines == [f"error: out='{root}': {root} is packed in {archive}, which is read, never written: unpack it "
                                     f"(unzip {archive.name} in {archive.parent}) to add runs to it, or choose another out="]
    assert fake == [] and not root.exists()
    assert export.main([str(root / "synthetic" / "mi_em" / "seed0")]) == 2
    assert capsys.readouterr().err.strip() == (f"error: {root / 'synthetic/mi_em/seed0'} is a run of the packed root {archive}, "
                                               "which is read, never written: name an --out")


def test_tabulate_writes_the_same_tables_from_a_packed_root(made, tmp_path, capsys):
    """A study command reads a packed root as the folder: the same Markdown and PNG bytes, from
    the folder's name, the archive's and the Parquet table's."""
    root = _copy(made, tmp_path)
    assert tabulate.main(["--root", str(root), "--at", "2", "--out", str(tmp_path / "loose")]) == 0
    pack(root, remove=True)
    for i, name in enumerate((root, outputs(root)["archive"], outputs(root)["parquet"])):
        assert tabulate.main(["--root", str(name), "--at", "2", "--out", str(tmp_path / f"packed{i}")]) == 0
        assert _files(tmp_path / f"packed{i}") == _files(tmp_path / "loose")
    capsys.readouterr()


def test_pack_all_packs_every_root_and_names_the_pages_that_read_them(made, tmp_path, capsys):
    results = tmp_path / "results"
    for name in ("a_runs", "a_runs_long"):
        shutil.copytree(made, results / name)
    (results / "tables").mkdir()
    (results / "page.md").write_text("from `results/a_runs` and a_runs_long/\n")
    (results / "tables" / "t.md").write_text("made from a_runs_long\n")
    (results / "other.md").write_text("nothing here\n")
    assert pack_command.main(["--all", str(results), "--remove", "--format", "zip"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0] for line in out[:2]] == [f"packed {results / 'a_runs'}", f"packed {results / 'a_runs_long'}"]
    assert f"- {results / 'page.md'}: a_runs.parquet, a_runs_long.parquet" in out
    assert f"- {results / 'tables' / 't.md'}: a_runs_long.parquet" in out and not any("other.md" in x for x in out)
    assert sorted(p.name for p in results.iterdir()) == sorted(
        [f"a_runs{s}" for s in (".zip", ".parquet", ".meta.json")]
        + [f"a_runs_long{s}" for s in (".zip", ".parquet", ".meta.json")] + ["other.md", "page.md", "tables"])
    assert len(load_runs(results / "a_runs_long")) == 12


def test_a_table_that_is_not_one_is_one_line(tmp_path):
    import hashlib

    (tmp_path / "x.parquet").write_bytes(b"not parquet")
    (tmp_path / "x.meta.json").write_text(json.dumps({"files": {"x.parquet": {"bytes": 11, "sha256": hashlib.sha256(b"not parquet").hexdigest()}}}))
    with pytest.raises(Damaged, match=f"^{tmp_path / 'x.parquet'} is not a table of runs \\("):
        load_runs(tmp_path / "x.parquet")
    with pytest.raises(NotARun):
        read_run(tmp_path / "missing" / "synthetic" / "mi_em" / "seed0")



# ---- issue 46: packing never loses or hides a run -------------------------------------------------


def _unpack(archive: pathlib.Path, into: pathlib.Path, only: str | None = None) -> None:
    """The archive's members (those under <top>/<only>/ if given) written under `into`, the
    folder it packed (the standard library's reading: the reference), existing files replaced."""
    with tempfile.TemporaryDirectory() as scratch:
        top = _extracted(archive, pathlib.Path(scratch))
        source = top / only if only else top
        shutil.copytree(source, into / only if only else into, dirs_exist_ok=True)


def _stderr_line(capsys) -> str:
    (line,) = capsys.readouterr().err.splitlines()
    return line


def test_a_folder_made_again_from_part_of_its_archive_is_never_packed_over_it(made, tmp_path, capsys):
    """`pack r --remove`, then r/ made again with one run of it (a partial unzip), then `pack r`:
    refused in one line (2) naming the runs only the archive holds; the archive and the folder as
    they were, and load_runs of the folder warns that the archive beside it is not read. Unpacked
    whole over the folder, it packs again, to the same archive."""
    root = _copy(made, tmp_path)
    assert pack_command.main([str(root), "--remove"]) == 0
    archive = outputs(root)["archive"]
    packed_bytes = archive.read_bytes()
    _unpack(archive, root, "synthetic/mi_em/seed0")
    before = _files(root)
    capsys.readouterr()
    assert pack_command.main([str(root)]) == 2  # it holds the run's lock while it looks: its lock file is made, as a writer's
    assert _stderr_line(capsys) == (f"error: {archive} holds 2 runs the folder does not (synthetic/eps07/seed0, ...): packing {root} "
                                    f"would lose them; unpack the archive over the folder first (unzip {archive.name} in "
                                    f"{archive.parent}), or move it away")
    assert archive.read_bytes() == packed_bytes and _files(root) == before | {"synthetic/mi_em/seed0.lock": b""}
    (warning,) = _warned(root)
    assert warning == (f"load_runs: {archive} beside {root} is not read: the folder on disk is (an archive stands only for a "
                       f"folder that is not there); load_runs({str(archive)!r}) reads the archive")
    _unpack(archive, root)
    assert pack_command.main([str(root)]) == 0
    assert archive.read_bytes() == packed_bytes


def test_every_run_is_locked_for_the_whole_packing(made, tmp_path, monkeypatch):
    """A run's lock as its writer takes it (filelock, RunFolder.acquire) is held by pack from before
    it reads the runs until the folder is gone: a resume started while the archive is written or the
    folder removed is Busy. It used to be checked once, at the scan, so a run locked after it had
    its files deleted under its writer."""
    from filelock import FileLock, Timeout

    from mjx_mips.experiment import packing

    root = _copy(made, tmp_path)
    runs = ["synthetic/mi_em/seed0", "synthetic/mi_em/seed1", "synthetic/eps07/seed0"]
    checked = []

    def locked_out(where: str) -> None:
        for run in runs:
            lock = FileLock(str((root if root.exists() else packing.removing_folder(root)) / f"{run}.lock"))
            with pytest.raises(Timeout):
                lock.acquire(timeout=0)
        checked.append(where)

    real_write, real_delete = packing.atomic_write, getattr(packing, "_delete", None)
    monkeypatch.setattr(packing, "atomic_write", lambda path, data: (locked_out(path.name), real_write(path, data))[1])
    monkeypatch.setattr(packing, "_delete", lambda *a: (locked_out("delete"), real_delete(*a))[1], raising=False)
    pack(root, remove=True)
    assert checked == ["study_runs.zip", "study_runs.parquet", "study_runs.meta.json", "delete"]
    assert not root.exists() and len(load_runs(root)) == 12


def test_two_packings_of_one_root_at_once_the_second_is_busy(made, tmp_path, monkeypatch, capsys):
    """A second `pack --remove` started while the first writes its archive: Busy (4), one line,
    nothing of its own written; the first finishes. The second used to pack too, and the loser of
    the removal said "cannot write ... checkpoint.npz" for a file it failed to read."""
    from mjx_mips.experiment import packing

    root = _copy(made, tmp_path)
    statuses, real_write = [], packing.atomic_write

    def write(path, data):
        if not statuses:
            statuses.append("started")  # once: the second packing's own writes (if it gets to any) go through
            statuses[:] = [pack_command.main([str(root), "--remove"]), _stderr_line(capsys)]
        real_write(path, data)

    monkeypatch.setattr(packing, "atomic_write", write)
    assert pack(root, remove=True)["runs"] == 3
    assert statuses[0] == 4 and statuses[1].startswith(f"error: {root / 'synthetic'}") and "is being written by" in statuses[1]
    assert not root.exists() and len(load_runs(root)) == 12


def test_the_archive_is_synced_and_read_back_from_disk_before_the_first_removal(made, tmp_path, monkeypatch, capsys):
    """The folder holding the outputs is fsynced after their renames and before the root is touched;
    an archive that does not read back from disk as written (a disk that did not keep it) stops
    the removal: status 6, one line, the folder whole."""
    from mjx_mips.experiment import packing

    root = _copy(made, tmp_path)
    events, real_sync, real_rename = [], getattr(packing, "sync_folder", None), os.rename
    monkeypatch.setattr(packing, "sync_folder", lambda f: (events.append(("sync", pathlib.Path(f))), real_sync(f))[1], raising=False)
    monkeypatch.setattr(os, "rename", lambda a, b: (events.append(("rename", pathlib.Path(a))), real_rename(a, b))[1])
    pack(root, remove=True)
    assert events.index(("sync", root.parent)) < events.index(("rename", root))

    monkeypatch.undo()
    root = _copy(made, tmp_path / "again")
    before, real_write = _files(root), packing.atomic_write

    def lossy(path, data):  # the archive as a failing disk would give it back
        real_write(path, data)
        if path.name.endswith(".zip"):
            with open(path, "r+b") as f:
                f.seek(len(data) // 2)
                f.write(bytes([data[len(data) // 2] ^ 0xFF]))

    monkeypatch.setattr(packing, "atomic_write", lossy)
    capsys.readouterr()
    assert pack_command.main([str(root), "--remove"]) == 6
    line = _stderr_line(capsys)
    assert line == f"error: cannot write {outputs(root)['archive']} (read back from disk, it differs from what was written): {root} is kept"
    assert _files(root) == before


@pytest.mark.parametrize("nth", [1, 6])
def test_an_interrupted_removal_leaves_the_archive_the_only_reading_and_the_rerun_finishes_it(made, tmp_path, monkeypatch, capsys, nth):
    """Ctrl-C (the handler's KeyboardInterrupt) at the nth file deleted by `pack --remove`:
    load_runs of the root reads every run, from the archive, without a word; the same command run
    again finishes the removal (0, one line). It used to leave a half-removed folder beside the
    archive that load_runs read 4, 3 or 0 runs of, and the rerun exited 5."""
    root = _copy(made, tmp_path)
    df = load_runs(root)
    real_unlink, calls = os.unlink, []

    def unlink(path, *a, **kw):
        calls.append(path)
        if len(calls) == nth:
            raise KeyboardInterrupt
        return real_unlink(path, *a, **kw)

    monkeypatch.setattr(os, "unlink", unlink)
    with pytest.raises(KeyboardInterrupt):
        pack_command.main([str(root), "--remove"])
    monkeypatch.undo()
    capsys.readouterr()
    removing = root.with_name(root.name + ".removing")
    assert not root.exists() and removing.is_dir()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pd.testing.assert_frame_equal(load_runs(root), df, check_exact=True)
    assert pack_command.main([str(root), "--remove"]) == 0
    assert capsys.readouterr().out == (f"packed {root}: its folder's removal, interrupted before, finished "
                                       f"({outputs(root)['archive']} holds it)\n")
    assert not removing.exists() and not root.exists()
    pd.testing.assert_frame_equal(load_runs(root), df, check_exact=True)


def test_a_read_only_run_folder_keeps_the_whole_folder(made, tmp_path):
    """One run folder that cannot be written: `pack --remove` (permissions in force: a user, or
    root in a user namespace) exits 6 with one line saying the folder is kept, and it is, every file;
    the archive is written. It used to delete 13 of the 17 files first."""
    from _cli import ENV, unprivileged

    prefix = unprivileged()
    root = _copy(made, tmp_path)
    run = root / "synthetic" / "mi_em" / "seed1"
    before = _files(root)
    run.chmod(0o555)
    try:
        r = subprocess.run([*prefix, sys.executable, "-c", "import sys; from mjx_mips.commands import pack; "
                            "sys.exit(pack.main(sys.argv[1:]))", str(root), "--remove"],
                           capture_output=True, text=True, env=ENV, timeout=300)
    finally:
        run.chmod(0o755)
    assert r.returncode == 6, r.stderr
    assert r.stderr.splitlines() == [f"error: {run} is read-only (or not this user's): {root} is kept whole beside its archive "
                                     f"{outputs(root)['archive']}; make it writable and pack again with --remove"]
    assert _files(root) == before and outputs(root)["archive"].is_file()


def test_packing_in_the_other_format_leaves_one_archive(made, tmp_path):
    """`pack r --format tar.xz --remove` after `pack r` (zip): the zip is removed once the tar.xz
    holds all it held, so load_runs reads the runs the table holds. Two archives of one root (made
    by hand) are refused in one line. The older zip used to stay and be read instead."""
    root = _copy(made, tmp_path)
    pack(root, ".zip")
    (root / "synthetic" / "mi_em" / "seed0" / "notes.txt").write_text("after the first packing\n")
    pack(root, ".tar.xz", remove=True)
    assert not outputs(root, ".zip")["archive"].exists() and outputs(root, ".tar.xz")["archive"].is_file()
    assert packed.locate(root / "synthetic/mi_em/seed0/notes.txt").read_text() == "after the first packing\n"
    pd.testing.assert_frame_equal(load_runs(root), load_runs(outputs(root)["parquet"]), check_exact=True)
    other = _copy(made, tmp_path / "other")
    pack(other, ".zip")
    shutil.copy(outputs(other, ".zip")["archive"], outputs(root, ".zip")["archive"])
    with pytest.raises(Damaged) as e:
        load_runs(root)
    assert str(e.value) == (f"{root} is packed twice, in {outputs(root, '.zip')['archive']} and {outputs(root, '.tar.xz')['archive']}: "
                            f"one of them is stale; keep the one {root.name}.meta.json names and move the other away")


def _rewritten(table: pathlib.Path, edit) -> None:
    """table rewritten by pyarrow with edit(its Arrow table), its schema's metadata kept."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    t = pq.read_table(table)
    meta = t.schema.metadata
    pq.write_table(edit(t, pa).replace_schema_metadata(meta), table)


EDITS = {
    "value": lambda t, pa: t.set_column(t.schema.get_field_index("mean_reward"), "mean_reward",
                                        pa.array(np.asarray(t["mean_reward"]) + 1.0)),
    "column-dropped": lambda t, pa: t.drop_columns(["mean_reward"]),
    "column-added": lambda t, pa: t.append_column("extra", pa.array(np.zeros(len(t)))),
    "rows-duplicated": lambda t, pa: pa.concat_tables([t, t]),
}


@pytest.mark.parametrize("edit", [*EDITS, "no-record"])
def test_a_table_other_than_its_record_says_is_refused(made, tmp_path, edit):
    """<root>.parquet edited (a value, a column dropped or added, rows duplicated) or without the
    <root>.meta.json that records its sha256: one line, Damaged, never read as runs. It used to load
    without a word."""
    root = _copy(made, tmp_path)
    pack(root)
    paths = outputs(root)
    if edit == "no-record":
        paths["about"].unlink()
        why = f"cannot be checked: {paths['about'].name}, which records its sha256, is not beside it"
    else:
        _rewritten(paths["parquet"], EDITS[edit])
        why = f"is not the table {paths['about'].name} records (its sha256 differs: edited or replaced?)"
    with pytest.raises(Damaged) as e:
        load_runs(paths["parquet"], strict=False)
    assert str(e.value).startswith(f"{paths['parquet']} {why}")


@pytest.mark.parametrize("strict", [False, True])
def test_load_runs_of_what_is_no_root_raises(made, tmp_path, strict):
    """A missing path, a file that is neither an archive nor a table, a table's CSV copy: NotARun
    naming it, strict or not. Each used to be an empty DataFrame, as a root without runs is."""
    root = _copy(made, tmp_path)
    pack(root, csv=True)
    (tmp_path / "notes.txt").write_text("x")
    for path, why in ((tmp_path / "missing", "is not there: a root of runs"), (tmp_path / "notes.txt", "is a file, not a root of runs"),
                      (outputs(root)["csv"], "is the CSV copy of a table: load_runs reads the table itself")):
        with pytest.raises(NotARun) as e:
            load_runs(path, strict=strict)
        assert str(e.value).startswith(f"{path} {why}"), str(e.value)
    (tmp_path / "empty").mkdir()
    assert load_runs(tmp_path / "empty", strict=strict).empty  # a root without runs is one


def test_tabulate_of_a_table_whose_metadata_is_not_a_mapping_is_one_line(made, tmp_path, capsys):
    """A Parquet table (recorded as it is) whose mjx_mips metadata is a JSON list: tabulate says
    it in one line, status 5. It was an AttributeError traceback."""
    import hashlib

    import pyarrow.parquet as pq

    root = _copy(made, tmp_path)
    pack(root)
    paths = outputs(root)
    _rewritten(paths["parquet"], lambda t, pa: t.replace_schema_metadata({b"mjx_mips": b"[1, 2]"}))
    t = pq.read_table(paths["parquet"])
    pq.write_table(t.replace_schema_metadata({b"mjx_mips": b"[1, 2]"}), paths["parquet"])
    data = paths["parquet"].read_bytes()
    about = json.loads(paths["about"].read_text())
    about["files"][paths["parquet"].name] = {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
    paths["about"].write_text(json.dumps(about))
    capsys.readouterr()
    assert tabulate.main(["--root", str(paths["parquet"]), "--out", str(tmp_path / "t")]) == 5
    assert _stderr_line(capsys) == (f"error: {paths['parquet']} is not a table of runs (ValueError: its mjx_mips metadata is not "
                                    "the mapping sweeps/pack.py writes)")


# ---- issue 46: every reader bounded ---------------------------------------------------------------


def _peak_bytes(fn) -> int:
    """The most memory Python allocated while fn() ran (tracemalloc: every bytes object counts)."""
    import tracemalloc

    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


@pytest.mark.parametrize("fmt", FORMATS)
def test_opening_an_archive_allocates_what_it_holds_not_its_bound(made, tmp_path, fmt):
    """load_runs of a packed root of a few kB allocates a few MB at most: the archive file is never
    read whole (a zip) nor with a buffer of its bound. open_archive read 2**32 + 1 bytes up front,
    so every packed root failed under a 3 GB address limit."""
    root = _copy(made, tmp_path)
    pack(root, fmt, remove=True)
    packed._OPEN.clear()
    assert _peak_bytes(lambda: load_runs(root)) < 2**25


@pytest.mark.parametrize("fmt", FORMATS)
def test_a_member_larger_than_any_run_file_is_refused_before_it_is_decompressed(tmp_path, monkeypatch, fmt):
    """A 64 MiB member of zeros (a few kB compressed) in an archive whose members may hold 1 MiB
    (files.MAX_FILE_BYTES, lowered for the test: the bound is the same code at any size): refused
    whole, in one line, by its header, and no more than a few MiB allocated. A tar.xz's member was
    decompressed whole (a 3.5 GiB one took 46 s and 7.5 GB)."""
    monkeypatch.setattr(packed, "MAX_FILE_BYTES", 2**20)
    big = 2**26
    path = tmp_path / f"r{fmt}"
    if fmt == ".zip":
        with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("r/x/y/seed0/config.yaml", b"task: x\n")
            with z.open("r/x/y/seed0/metrics.jsonl", "w", force_zip64=True) as f:
                for _ in range(big // 2**20):
                    f.write(bytes(2**20))
    else:
        import lzma

        with lzma.open(path, "wb", preset=0) as xz, tarfile.open(fileobj=xz, mode="w|") as t:
            info = tarfile.TarInfo("r/x/y/seed0/metrics.jsonl")
            info.size = big
            t.addfile(info, io.BufferedReader(io.BytesIO(bytes(big))))
    assert path.stat().st_size < 2**20
    packed._OPEN.clear()
    errors = []

    def load():
        try:
            load_runs(path)
        except Damaged as e:
            errors.append(str(e))

    assert _peak_bytes(load) < 2**23
    assert errors == [f"{path} is not an archive of a results root (its member 'r/x/y/seed0/metrics.jsonl' holds {big} bytes, "
                      f"more than any run's file ({2**20})); pack the root's folder with python sweeps/pack.py"]


def test_a_tar_that_decompresses_past_the_bound_is_refused_before_it_is_held(tmp_path, monkeypatch):
    """A tar.xz of many members, each within the bound, more than MAX_PACKED_BYTES in all (lowered
    for the test): refused in one line once the bound is passed, without holding the rest."""
    monkeypatch.setattr(packed, "MAX_PACKED_BYTES", 2**22)
    path = tmp_path / "r.tar.xz"
    with tarfile.open(path, "w:xz", preset=0) as t:
        for i in range(32):
            info = tarfile.TarInfo(f"r/x/y/seed0/f{i}")
            info.size = 2**20
            t.addfile(info, io.BytesIO(bytes(2**20)))
    with pytest.raises(Damaged, match=f"its members hold more than {2**22} bytes"):
        packed.open_archive(path)


# ---- issue 46: what packing and the readers refuse, one line each --------------------------------


def test_roots_and_names_an_archive_cannot_hold_are_refused_in_one_line(made, tmp_path, capsys, monkeypatch):
    """'.', '..', a root with a newline, a file named with a tab or a backslash, a run file larger
    than any run's (a sparse 1.1 GB file): status 2 and one line each, nothing written. They were a
    ValueError (1), status 5, a cut message, "r.zip is not an archive" (5, of an archive never
    written) and "cannot write" (6)."""
    root = _copy(made, tmp_path)

    def refused(argv, text) -> None:
        assert pack_command.main(argv) == 2
        line = _stderr_line(capsys)
        assert line == f"error: {text}", line

    monkeypatch.chdir(root)
    refused(["."], ".: name the root by its own name, not '.' or '..' (its archive and tables are named after it, beside it: "
                   f"pack {root.name} from the folder above)")
    monkeypatch.chdir(root / "synthetic")
    refused([".."], "..: name the root by its own name, not '.' or '..' (its archive and tables are named after it, beside it: "
                    f"pack {root.name} from the folder above)")
    refused([str(root) + "\nx"], f"argument roots: {str(root) + chr(10) + 'x'!r} holds a control character (a newline, a tab, ...)")
    for name, why in (("a\tb.txt", "holds a control character (a tab, a newline, ...)"),
                      ("a\\b.txt", "holds a backslash, a folder separator to some unpackers")):
        (root / name).write_text("mine")
        refused([str(root)], f"{root / name}: its name {why}: an archive would not hold it as it is; rename it, then pack")
        (root / name).unlink()
    big = root / "synthetic" / "mi_em" / "big.log"
    with open(big, "wb") as f:
        f.truncate(11 * 10**8)
    refused([str(root)], f"{big} cannot be read (larger than {2**30} bytes, more than a file of its kind holds): nothing was written")
    assert not any(p.exists() for p in outputs(root).values())


def test_empty_folders_are_packed_and_so_never_removed_unseen(made, tmp_path):
    """A folder holding nothing (a user's notes/, an empty label folder): in the archive, as the
    standard library extracts it; --remove used to drop them."""
    root = _copy(made, tmp_path)
    (root / "notes").mkdir()
    (root / "synthetic" / "empty_label").mkdir()
    pack(root, remove=True)
    top = _extracted(outputs(root)["archive"], tmp_path / "x")
    assert (top / "notes").is_dir() and (top / "synthetic" / "empty_label").is_dir()
    assert packed.locate(root / "notes").is_dir()


def test_a_zip_written_by_writestr_reads_its_runs(made, tmp_path):
    """zipfile.writestr(name, data) gives each member the mode 0o600 without file-type bits:
    regular files. Every run read as "no config.yaml"."""
    root = _copy(made, tmp_path)
    files = _files(root)
    path = tmp_path / "plain" / f"{root.name}.zip"
    path.parent.mkdir()
    with zipfile.ZipFile(path, "w") as z:
        for name, data in files.items():
            z.writestr(f"{root.name}/{name}", data)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pd.testing.assert_frame_equal(load_runs(path), load_runs(root), check_exact=True)


def test_an_archive_stands_only_for_a_root_as_load_runs_reads_it(made, tmp_path, capsys):
    """root/<task>.zip (a task's folder zipped by hand) holds no run load_runs lists, and load_run
    reads none from it either (it did); a path leaving an archive by '..' is NotARun, one line
    through the commands (a raw ValueError)."""
    from mjx_mips.commands import export

    root = _copy(made, tmp_path)
    task = root / "synthetic"
    task.with_name("synthetic.zip").write_bytes(packed.archive_bytes("synthetic", sorted(_files(task).items())))
    shutil.rmtree(task)
    with pytest.raises(NotARun, match="an archive packs a root of runs, whose runs lie at <task>/<label>/seed<k> inside it"):
        load_run(root / "synthetic" / "mi_em" / "seed0")
    assert load_runs(root).empty
    pack(_copy(made, tmp_path / "p"), remove=True)
    up = outputs(tmp_path / "p" / "results" / made.name)["archive"] / ".."
    with pytest.raises(NotARun, match=r"is no path inside the packed root .*: its '\.\.' leads above the archive's top folder"):
        load_run(up)
    capsys.readouterr()
    for main, argv in ((tabulate.main, ["--root", str(up), "--out", str(tmp_path / "t")]), (export.main, [str(up / "x" / "y" / "z"), "--out", str(tmp_path / "e.npz")])):
        assert main(argv) == 2
        assert "its '..' leads above the archive's top folder" in _stderr_line(capsys)


@pytest.mark.parametrize("fmt", FORMATS)
def test_a_member_both_a_file_and_a_folder_makes_the_archive_foreign(tmp_path, fmt):
    path = _raw(tmp_path / f"r{fmt}", [CONFIG, ("r/x/y/seed0/config.yaml/inner", b"x")])
    with pytest.raises(Damaged) as e:
        load_runs(path)
    assert str(e.value) == (f"{path} is not an archive of a results root (it holds r/x/y/seed0/config.yaml both as a file and as a "
                            "folder); pack the root's folder with python sweeps/pack.py")


@pytest.mark.slow
@pytest.mark.parametrize("sig", ["KILL", "TERM", "INT"])
def test_a_signal_during_the_removal_of_a_real_process_leaves_the_archive_the_only_reading(made, tmp_path, sig):
    """`python sweeps/pack.py r --remove` SIGKILLed, or sent SIGTERM or SIGINT (one line, 130),
    right after its third deletion: load_runs(r) reads every run from the archive, without a
    word, and the same command run again finishes the removal. Each used to leave a half-removed
    folder beside the archive, read in part."""
    from _cli import ENV

    root = _copy(made, tmp_path)
    df = load_runs(root)
    script = pathlib.Path(__file__).resolve().parent.parent / "sweeps" / "pack.py"
    helper = pathlib.Path(__file__).resolve().parent / "_kill_at_write.py"
    r = subprocess.run([sys.executable, str(helper), "--nth-unlink", "3", sig, "--", str(script), str(root), "--remove"],
                       capture_output=True, text=True, env=ENV, timeout=300)
    if sig == "KILL":
        assert r.returncode == -9
    else:
        assert r.returncode == 130 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not root.exists() and root.with_name(root.name + ".removing").is_dir()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pd.testing.assert_frame_equal(load_runs(root), df, check_exact=True)
    r = subprocess.run([sys.executable, str(script), str(root), "--remove"], capture_output=True, text=True, env=ENV, timeout=300)
    assert r.returncode == 0 and "removal, interrupted before, finished" in r.stdout, r.stderr
    assert not root.with_name(root.name + ".removing").exists()
    pd.testing.assert_frame_equal(load_runs(root), df, check_exact=True)


def test_every_committed_root_holds_its_rows_once():
    """results/ (issue 45.4): each packed root is one archive (its run folders) and one Parquet
    table, its record naming exactly those two and each of them there; no CSV copy committed."""
    results = pathlib.Path(__file__).resolve().parent.parent / "results"
    records = sorted(results.glob("*.meta.json"))
    assert records
    for record in records:
        root = record.name[: -len(".meta.json")]
        about = json.loads(record.read_text())
        assert sorted(about["files"]) == sorted([about["archive"], f"{root}.parquet"]), record.name
        assert about["tables"] == {"parquet": f"{root}.parquet"}, record.name
        assert all((results / name).is_file() for name in about["files"]), record.name
