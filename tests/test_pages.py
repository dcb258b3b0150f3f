"""Every committed study page a command makes reproduces from packed roots (issue 39): its command,
as the page says it was made (tests/_pages.py), run on the packed roots it reads writes the page
byte for byte, and its figures pixel for pixel (decoded: a PNG's bytes also hold matplotlib's
version and zlib's choices, which say nothing of the drawing). A page a later commit's code
would write otherwise from the same runs (`Page.stale` says which and why) is held instead to
what the command writes now from the same roots as folders (unpacked from the archives). Where
results/ still holds a root as a folder, a copy of it is packed first (python sweeps/pack.py's
pack, the folder removed); once results/ is packed, its archives are read as they are. Full tier: every table of a root
is made again, and the switch pages re-simulate their runs' batches at the switch."""
import importlib
import importlib.util
import shutil

import numpy as np
import pytest

from _pages import LOOSE, PAGES, RESULTS, made, resolved
from mjx_mips.experiment.packed import FORMATS
from mjx_mips.experiment.packing import pack

MADE = made(PAGES)


@pytest.fixture(scope="module")
def packed_results(tmp_path_factory):
    """A working directory whose results/ holds every root the pages read, packed, and the loose
    folders their commands read beside them (links to the committed ones)."""
    base = tmp_path_factory.mktemp("packed")
    results = base / "results"
    results.mkdir()
    for name in sorted({r for p in PAGES for r in p.roots}):
        archives = [RESULTS / f"{name}{f}" for f in FORMATS if (RESULTS / f"{name}{f}").is_file()]
        if archives and not (RESULTS / name).is_dir():
            (results / archives[0].name).symlink_to(archives[0])
        else:
            shutil.copytree(RESULTS / name, results / name)
            pack(results / name, remove=True)
    for name in LOOSE:
        (results / name).symlink_to(RESULTS / name)
    return base


@pytest.fixture(scope="module")
def folder_results(packed_results, tmp_path_factory):
    """The same roots as folders, unpacked from those archives: what a stale page's command on
    the packed roots is held to."""
    base = tmp_path_factory.mktemp("folders")
    results = base / "results"
    results.mkdir()
    for archive in sorted((packed_results / "results").iterdir()):
        if archive.name.endswith(FORMATS):
            shutil.unpack_archive(archive.resolve(), results)
    for name in LOOSE:
        (results / name).symlink_to(RESULTS / name)
    return base


def _pixels(path) -> np.ndarray:
    """A PNG decoded: [H, W, channels] floats."""
    import matplotlib.image

    return matplotlib.image.imread(path)


def _make(job, where, out, monkeypatch, capsys) -> None:
    """Run the job's command in the working directory `where`, writing into out."""
    monkeypatch.chdir(where)
    out.mkdir()
    status = importlib.import_module(f"mjx_mips.commands.{job.command}").main(resolved(job.argv, out))
    assert status == 0, capsys.readouterr().err[-3000:]


def _same(a, b, what: str) -> None:
    """A page byte for byte, a figure pixel for pixel."""
    if str(a).endswith(".png"):
        np.testing.assert_array_equal(_pixels(a), _pixels(b), err_msg=what)
    else:
        assert a.read_bytes() == b.read_bytes(), what


@pytest.mark.slow
@pytest.mark.parametrize("job", MADE, ids=str)
def test_each_page_reproduces_from_its_packed_roots(packed_results, request, tmp_path, monkeypatch, capsys, job):
    assert not any((packed_results / "results" / r).exists() for r in job.roots)  # only the archives are there
    _make(job, packed_results, tmp_path / "packed", monkeypatch, capsys)
    if job.stale:  # the command's output now, from the same roots as folders (the page's reason in _pages.py)
        _make(job, request.getfixturevalue("folder_results"), tmp_path / "folders", monkeypatch, capsys)
    for page in job.pages:
        against = tmp_path / "folders" if page.stale else RESULTS
        for committed, written in ((page.page, page.written), *page.also):
            _same(tmp_path / "packed" / written, against / (written if page.stale else committed), committed)


def test_the_pages_are_the_committed_ones_and_their_commands_are_real():
    """Fast: every page listed is committed with its figures, its roots are in results/ (as a
    folder or packed), its command is a command of the package, and the pages one command line
    makes are grouped (tabulate's per-task tables) without losing one."""
    for page in PAGES:
        assert (RESULTS / page.page).is_file() and all((RESULTS / c).is_file() for c, _ in page.also), page
        assert all((RESULTS / r).is_dir() or any((RESULTS / f"{r}{f}").is_file() for f in FORMATS) for r in page.roots), page
        assert importlib.util.find_spec(f"mjx_mips.commands.{page.command}") is not None, page.command
    assert sorted(p.page for m in MADE for p in m.pages) == sorted(p.page for p in PAGES)
    assert len(MADE) < len(PAGES)  # the cpu and gpu tables share their tabulate calls
    assert all(len(p.stale) > 40 for m in MADE for p in m.stale)  # a stale page says why it is
