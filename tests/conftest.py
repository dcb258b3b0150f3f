"""Test-wide settings: CPU, float32 on the device side, and the JAX compilation cache.

The persistent cache keeps MJX compiles (about 20 s per arm on a CPU) from being paid twice
across test files and across CI runs on the same machine.
"""
import os
import pathlib

os.environ.setdefault("JAX_PLATFORMS", "cpu")
# jaxlib's CPU LAPACK kernels call OpenBLAS; its own threads fight XLA's for 2 cores and make
# batched QR ~30x slower here. Read when OpenBLAS loads, so it is set before anything imports it.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import jax  # noqa: E402

_CACHE = pathlib.Path(__file__).resolve().parent.parent / ".jax_cache"
os.environ.setdefault("MJX_MIPS_CACHE", str(_CACHE))  # sweeps/run.py in subprocesses shares it
jax.config.update("jax_compilation_cache_dir", str(_CACHE))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)


# --------------------------------------------------------------------------- the suite itself
# No test may read or write a user's results: every run goes to an explicit out= in a temporary
# folder (tests/_cli.py refuses a command line without one). This checks it for the whole
# session: the default results root runs/ and Hydra's default output folders, of the repository
# and of the working directory, are as they were before the first test.
import stat  # noqa: E402

import pytest  # noqa: E402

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
