"""The installed jaxlib is never handed a setting it does not know, and MJX's import is quiet.

jaxlib 0.11 aborts the whole process (no Python exception) on an XLA_FLAGS entry it does not know,
so the check that matters runs `import mjx_mips` and a jitted MJX step in a fresh interpreter and
asserts a clean exit.
"""
import os
import subprocess
import sys

import jax
import numpy as np
import pytest

from mjx_mips import backend

SCRIPT = r"""
import os, sys
flags_before = os.environ.get("XLA_FLAGS")
import jax, jax.numpy as jnp
import mjx_mips
from mjx_mips import backend
from mjx_mips.rollout import make_rollout
from mjx_mips.tasks import get_task
import dataclasses
task = dataclasses.replace(get_task("viapoint"), horizon=4)
W = task.init_promp().mu_w[None].repeat(2, 0)
ro = backend.jit(make_rollout(task))(W)
jax.block_until_ready(ro)
assert bool(ro.finite.all()), ro.finite
assert os.environ.get("XLA_FLAGS") == flags_before, os.environ.get("XLA_FLAGS")
print("ok", jax.__version__, backend.compiler_options())
"""


@pytest.mark.slow
def test_import_and_a_jitted_mjx_rollout_exit_cleanly_in_a_fresh_process():
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    r = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.splitlines()[-1].startswith("ok")
    # mujoco.mjx prints these when warp-lang is missing; backend.mjx() keeps them from the user
    assert "Failed to import" not in r.stdout + r.stderr


def test_compiler_options_are_exactly_those_this_jaxlib_accepts():
    def compiles(options) -> bool:
        try:
            jax.jit(lambda x: x * 2, compiler_options=options).lower(np.float32(1)).compile()
        except Exception:
            return False
        return True

    opts = backend.compiler_options()
    if jax.default_backend() != "cpu":
        assert opts is None
        return
    assert opts in (None, backend.CPU_COMPILER_OPTIONS)
    # a probe of our own, independent of backend's cache: options given iff the jaxlib takes them
    assert (opts is not None) == compiles(backend.CPU_COMPILER_OPTIONS)


def test_unknown_options_are_refused_not_fatal():
    # the property backend's probe relies on: a bad per-compilation option raises, in-process
    with pytest.raises(Exception, match="xla_no_such_option"):
        jax.jit(lambda x: x, compiler_options={"xla_no_such_option": True}).lower(np.float32(1)).compile()


def test_versions_name_what_a_record_needs():
    v = backend.versions()
    assert v["jax"] == jax.__version__ and v["mujoco"] and v["mujoco_mjx"] and v["device"]


NO_WARP = r"""
import sys
from mjx_mips import backend
from mjx_mips.experiment import cli, train
from mjx_mips.tasks import get_task
for task in ("viapoint", "hole_insert"):  # hole_insert: the task GPU_PHYSICS may give MuJoCo Warp on a GPU
    exp = train.experiment(task, "mi_em", batch=8)  # physics=auto, resolved as the command line resolves it
    assert exp.run.physics == "jax", exp.run.physics
    train.search_of(exp, get_task(task))  # the model checked and put on the device, MJX imported
backend.versions()
print(sorted(m for m in sys.modules if m.split(".")[0] in ("warp", "mujoco_warp")))
"""


def test_nothing_imports_warp_unless_physics_warp_asks_for_it():
    """A run with physics=jax (auto on the CPU) imports neither warp-lang nor mujoco-warp, even
    where they are installed: MJX's own route to them stays hidden (backend.mjx()), and the
    physics is chosen without importing them (warp-lang's import: 3.6 s per process on 2 cores)."""
    r = subprocess.run([sys.executable, "-c", NO_WARP], capture_output=True, text=True, timeout=600,
                       env=dict(os.environ, JAX_PLATFORMS="cpu"))
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.splitlines()[-1] == "[]", r.stdout


CACHED = r"""
import jax, jax.numpy as jnp
from mjx_mips import backend
backend.enable_compilation_cache()  # $MJX_MIPS_CACHE
print(float(jax.jit(lambda x: jnp.sum(x * 2.0 + 1.0))(jnp.arange(3.0))))
"""


def test_every_program_is_read_from_the_persistent_cache_by_the_next_process(tmp_path):
    """backend.enable_compilation_cache writes every program, however fast it compiled (JAX's
    default keeps only those that took 1 s), so a second process compiles none of them: each
    one it needs (a tiny jit, the one-operation programs around it) is a cache hit."""
    env = dict(os.environ, JAX_PLATFORMS="cpu", MJX_MIPS_CACHE=str(tmp_path / "cache"), JAX_LOG_COMPILES="1")
    runs = [subprocess.run([sys.executable, "-c", CACHED], capture_output=True, text=True, timeout=300, env=env) for _ in range(2)]
    for r in runs:
        assert r.returncode == 0 and r.stdout.split() == ["9.0"], r.stderr[-3000:]
    first, second = (r.stderr for r in runs)
    compiled = [line for line in second.splitlines() if line.startswith(("Compiling jit", "WARNING:jax._src.interpreters.pxla:Compiling"))]
    hits = [line for line in second.splitlines() if "Persistent compilation cache hit" in line]
    assert compiled and len(hits) == len(compiled), second[-3000:]
    assert "Persistent compilation cache hit" not in first and any((tmp_path / "cache").iterdir())
