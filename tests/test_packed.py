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
import pathlib
import shutil
import tarfile
import warnings
import zipfile

import numpy as np
import pandas as pd
import pytest
import yaml

from _fake_search import cli_run, fake  # noqa: F401 (fake: a fixture)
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
    assert not root.exists() and all(p.is_file() for p in paths.values())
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
    pack(one, fmt)
    pack(two, fmt)
    assert outputs(one, fmt)["archive"].read_bytes() == outputs(two, fmt)["archive"].read_bytes()
    assert outputs(one, fmt)["csv"].read_bytes() == outputs(two, fmt)["csv"].read_bytes()


def test_the_csv_holds_the_same_numbers_as_pandas_reads_it(made, tmp_path):
    """pandas.read_csv of the CSV.gz (its own parse: the reference) gives every numeric column's
    values exactly (floats spelled as Python spells them) and the text columns as they are."""
    root = _copy(made, tmp_path)
    df = load_runs(root)
    pack(root)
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
        [f"a_runs{s}" for s in (".zip", ".parquet", ".csv.gz", ".meta.json")]
        + [f"a_runs_long{s}" for s in (".zip", ".parquet", ".csv.gz", ".meta.json")] + ["other.md", "page.md", "tables"])
    assert len(load_runs(results / "a_runs_long")) == 12


def test_a_table_that_is_not_one_is_one_line(tmp_path):
    (tmp_path / "x.parquet").write_bytes(b"not parquet")
    with pytest.raises(Damaged, match=f"^{tmp_path / 'x.parquet'} is not a table of runs \\("):
        load_runs(tmp_path / "x.parquet")
    with pytest.raises(NotARun):
        read_run(tmp_path / "missing" / "synthetic" / "mi_em" / "seed0")

