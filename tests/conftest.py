"""Test-wide settings: CPU, float32 on the device side, the two tiers, and one JAX compilation
cache per session.

Tiers. `python -m pytest` runs the fast tier: every test not marked `slow`. `--full` runs every
test; the slow ones start real processes and kill or interrupt them, train Brax, or set up four
XLA devices (docs/testing.md lists both tiers' slowest tests). `-m EXPR` selects by marker as
usual and then deselects nothing.

Compilation cache. The session compiles into a temporary folder of its own, removed at its end:
no test reads or fills the user's cache (~/.cache/mjx_mips or $MJX_MIPS_CACHE), and every
process a test starts (sweeps/run.py reads $MJX_MIPS_CACHE) shares the session's, so an MJX
program compiled once (about 5 s per arm on a CPU) is loaded, not compiled, by the next process.
"""
import os
import pathlib
import shutil
import signal
import tempfile

os.environ.setdefault("JAX_PLATFORMS", "cpu")
# A suite started in the background of a non-interactive shell (`pytest &`, nohup, some CI
# runners) inherits SIGINT ignored, and every process it starts inherits that too until it installs
# its own handler: a Ctrl-C sent at a command's first statement would be lost, not refused
# (test_interrupts' INT-0.0 waited out its 300 s so). Python's own handler, set here, is reset to
# the default by exec, so the commands the tests start begin as from a terminal.
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)
# jaxlib's CPU LAPACK kernels call OpenBLAS; its own threads fight XLA's for 2 cores and make
# batched QR ~30x slower here. Read when OpenBLAS loads, so it is set before anything imports it.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

# One folder per session: made here (before anything compiles) unless a pytest-xdist controller
# made it already (its workers inherit the variable), removed by whoever made it.
_OWN_CACHE = "MJX_MIPS_TEST_SESSION_CACHE" not in os.environ
if _OWN_CACHE:
    os.environ["MJX_MIPS_TEST_SESSION_CACHE"] = tempfile.mkdtemp(prefix="mjx_mips-test-cache-")
CACHE = pathlib.Path(os.environ["MJX_MIPS_TEST_SESSION_CACHE"])
os.environ["MJX_MIPS_CACHE"] = str(CACHE)  # forced, not defaulted: never the user's cache
from mjx_mips import backend  # noqa: E402 (jax and numpy alone)

backend.enable_compilation_cache(str(CACHE))  # the commands' settings: every program cached


def pytest_unconfigure(config):
    if _OWN_CACHE and os.environ.get("PYTEST_XDIST_WORKER") is None:
        shutil.rmtree(CACHE, ignore_errors=True)


# --------------------------------------------------------------------------- the tiers
def pytest_addoption(parser):
    parser.addoption("--full", action="store_true", default=False,
                     help="the full tier: the tests marked slow too (real processes, kills, Brax training, 4 devices)")


# $MJX_MIPS_TEST_RUN_LENGTH=N: the session runs its first N tests alone. The README's test command
# (`python -m pytest -q`), run by tests/test_readme.py in the fast tier, gets its run length so.
RUN_LENGTH = "MJX_MIPS_TEST_RUN_LENGTH"


def pytest_collection_modifyitems(config, items):
    if not (config.getoption("--full") or config.option.markexpr):
        slow = [item for item in items if item.get_closest_marker("slow")]
        if slow:
            config.hook.pytest_deselected(items=slow)
            items[:] = [item for item in items if not item.get_closest_marker("slow")]
    length = os.environ.get(RUN_LENGTH)
    if length and len(items) > int(length):
        config.hook.pytest_deselected(items=items[int(length):])
        items[:] = items[: int(length)]


# --------------------------------------------------------------------------- shared fixtures
import pytest  # noqa: E402


@pytest.fixture
def fake(monkeypatch):
    """The fake search in place of make_search (tests/_fake_search.py: nothing compiles); the
    list of its calls."""
    import _fake_search

    return _fake_search.patch(monkeypatch)


# --------------------------------------------------------------------------- the suite itself
# No test may read or write a user's results: every run goes to an explicit out= in a temporary
# folder (tests/_cli.py refuses a command line without one). This checks it for the whole
# session: the default results root runs/ and Hydra's default output folders, of the repository
# and of the working directory, are as they were before the first test.
import stat  # noqa: E402

_REPO = pathlib.Path(__file__).resolve().parent.parent
_DEFAULT_OUTPUTS = ("runs", "outputs", "multirun")


def _snapshot(root: pathlib.Path):
    """Every entry under root: (kind, size, mtime) by relative path; None if root does not exist."""
    if not os.path.lexists(root):
        return None
    st = os.lstat(root)
    out = {".": (stat.S_IFMT(st.st_mode), st.st_mtime_ns)}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            path = os.path.join(dirpath, name)
            st = os.lstat(path)
            out[os.path.relpath(path, root)] = (stat.S_IFMT(st.st_mode), st.st_size, st.st_mtime_ns)
    return out


@pytest.fixture(scope="session")
def startup() -> float:
    """Seconds before a started script's first statement runs (_cli.startup_seconds): signals
    sent earlier than that are the interpreter's, not the script's."""
    from _cli import startup_seconds

    return startup_seconds()


@pytest.fixture(scope="session", autouse=True)
def _default_results_untouched():
    roots = {(base / name).absolute() for base in (_REPO, pathlib.Path.cwd()) for name in _DEFAULT_OUTPUTS}
    before = {root: _snapshot(root) for root in roots}
    yield
    changed = []
    for root, old in sorted(before.items()):
        new = _snapshot(root)
        if new != old:
            paths = sorted(k for k in set(old or {}) | set(new or {}) if (old or {}).get(k) != (new or {}).get(k))
            changed.append(f"{root}: {', '.join(paths[:5])}{' ...' if len(paths) > 5 else ''}")
    if changed:
        pytest.fail("tests changed the default results folders (every test must write to its own tmp folder): "
                    + "; ".join(changed), pytrace=False)
