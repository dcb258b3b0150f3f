"""What this library needs from the installed JAX, XLA and MuJoCo: compiler options chosen by what
the running jaxlib accepts, a quiet import of MuJoCo MJX, and the versions a result was made with.

Nothing here runs at import: `import mjx_mips` hands XLA no setting at all.

CPU compile options. XLA's CPU fusion emitters (the default of jaxlib 0.10) turn MJX's
kinematic-chain code into fusions whose cost grows steeply with chain depth and batch size. One
vmapped `mjx.step` of the 7-DoF arm at K = 8 on 2 CPU cores (measured 2026-12-14):

    jaxlib 0.10.2, emitters on (default)   compile 40 s, step 739 ms
    jaxlib 0.10.2, emitters off            compile  5 s, step 2.6 ms
    jaxlib 0.11.2 (option gone)            compile  9 s, step 2.8 ms

jaxlib 0.11 removed the option: handed to it through XLA_FLAGS it aborts the whole process
(`Unknown flag in XLA_FLAGS`), handed to it as a per-compilation option it raises
`INVALID_ARGUMENT: No such compile option`. So the option is never put in XLA_FLAGS; it is passed
per compilation (`jit` below), and only after a probe compilation showed that this jaxlib accepts
it. GPU compilations get no options.
"""
from __future__ import annotations

import contextlib
import functools
import io
import sys
from typing import Callable

import jax
import numpy as np

CPU_COMPILER_OPTIONS = {"xla_cpu_use_fusion_emitters": False}

# What mujoco.mjx prints on import when warp-lang is missing (it uses print, not logging or warnings).
_WARP_IMPORT_LINES = ("Failed to import warp", "Failed to import mujoco_warp")
warp_import_message: str | None = None  # what mujoco.mjx said about warp, if anything (None where mjx() hid it)


@functools.lru_cache(maxsize=None)
def _accepts(backend: str, options: tuple[tuple[str, object], ...]) -> bool:
    """Whether a probe compilation on `backend` (the default one) takes these options."""
    try:
        jax.jit(lambda x: x + 1, compiler_options=dict(options)).lower(np.float32(0)).compile()
    except Exception:  # jaxlib raises its own error type (XlaRuntimeError / JaxRuntimeError)
        return False
    return True


def compiler_options() -> dict | None:
    """Options for `jax.jit(..., compiler_options=...)` of anything that runs MJX on the default
    backend: CPU_COMPILER_OPTIONS on a CPU whose jaxlib accepts them, else None."""
    backend = jax.default_backend()
    if backend != "cpu":
        return None
    options = tuple(sorted(CPU_COMPILER_OPTIONS.items()))
    return dict(options) if _accepts(backend, options) else None


def jit(fn: Callable, **kwargs) -> Callable:
    """jax.jit(fn, **kwargs) with `compiler_options()`: the way to compile MJX code here.

    JAX refuses compiler options on a jit nested inside another traced function, so compile the
    outermost function with this and call plain functions inside it.
    """
    return jax.jit(fn, compiler_options=compiler_options(), **kwargs)


def xla_flags_for_cpu() -> str:
    """The CPU_COMPILER_OPTIONS as an XLA_FLAGS string for a *new* process whose own code jits MJX
    (brax.training, say), or "" where this jaxlib does not accept them (0.11 aborts on them).
    Decided by the probe in this process, so call it from the parent with the same jaxlib."""
    if compiler_options() is None:
        return ""
    return " ".join(f"--{k}={str(v).lower()}" for k, v in CPU_COMPILER_OPTIONS.items())


def install_device_put_replicated() -> bool:
    """Give jax back `device_put_replicated` (removed in JAX 0.10), which brax 0.14.2's trainers
    (PPO, SAC, APG, brax.training.pmap) still call: x -> a leading axis of len(devices), one
    slice on each device, as pmap expects. Does nothing where jax still has it. -> True if added.

    Call it before brax.training trains; it is the only change those trainers need here.
    """
    if hasattr(jax, "device_put_replicated"):
        return False

    def device_put_replicated(x, devices):
        devices = list(devices)
        mesh = jax.sharding.Mesh(np.asarray(devices), ("d",))
        sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("d"))

        def put(a):
            a = np.asarray(a) if not isinstance(a, jax.Array) else a
            return jax.device_put(jax.numpy.broadcast_to(a, (len(devices),) + tuple(a.shape)), sharding)

        return jax.tree.map(put, x)

    jax.device_put_replicated = device_put_replicated
    return True


def mjx():
    """The `mujoco.mjx` module, imported without its own MuJoCo Warp route and without the two
    lines it prints when warp-lang is absent.

    mujoco.mjx imports warp-lang and its bundled copy of MuJoCo Warp whenever warp-lang is
    installed, for its impl="warp", which nothing here uses (physics=warp is mjx_mips.warp_physics,
    on the mujoco-warp package): 3.6 s more per process on 2 CPU cores (4.3 s -> 7.9 s, 2026-12-22).
    So unless warp is imported already, that import runs with warp hidden (sys.modules["warp"]
    None, removed right after: a later `import warp` imports it as usual) and MJX takes warp for
    absent. The lines MJX prints about warp go to `warp_import_message` (None when it was
    hidden); anything else it prints on import is passed through.
    """
    global warp_import_message
    if "mujoco.mjx" in sys.modules:
        return sys.modules["mujoco.mjx"]
    hide = "warp" not in sys.modules
    buf = io.StringIO()
    try:
        if hide:
            sys.modules["warp"] = None
        with contextlib.redirect_stdout(buf):
            from mujoco import mjx as module
    finally:
        if hide and "warp" in sys.modules and sys.modules["warp"] is None:
            del sys.modules["warp"]
    kept, warp = [], []
    for line in buf.getvalue().splitlines():
        (warp if line.startswith(_WARP_IMPORT_LINES) else kept).append(line)
    if kept:
        print("\n".join(kept))
    warp_import_message = None if hide else "; ".join(warp) or None
    return module


def model_fingerprint(m) -> str:
    """A digest of a MuJoCo model's compiled contents (its MJB bytes): equal for equal models.
    Here, below both simulations (mjx_mips.rollout, mjx_mips.warp_physics), which key their
    compiled programs by it."""
    import hashlib

    import mujoco
    import numpy as np

    buf = np.empty(mujoco.mj_sizeModel(m), np.uint8)
    mujoco.mj_saveModel(m, None, buf)
    return hashlib.sha1(buf.tobytes()).hexdigest()


# Every program goes into the persistent cache, however fast it compiled and however small. JAX's
# defaults (0.10, 0.11) keep only programs that took at least 1 s to compile, so the small ones
# (the method's `sample`, the rollout's `prepare` and `finish`, the dozens of one-operation
# programs that building the initial distribution runs) were compiled again by every process:
# on one H200 about 3 s of a warm start of the main job (2026-12-25), on 2 CPU cores about 2 s.
CACHE_SETTINGS = {"jax_persistent_cache_min_compile_time_secs": 0.0,
                  "jax_persistent_cache_min_entry_size_bytes": -1}  # -1: no size limit, and none put in its place


def enable_compilation_cache(path: str | None = None) -> str:
    """Turn on JAX's persistent compilation cache, so a rerun does not compile again. Call it
    before anything compiles: JAX decides at its first compilation whether a process uses the
    cache at all.

    path: the cache folder; default $MJX_MIPS_CACHE, else $XDG_CACHE_HOME/mjx_mips/jax (that is
    ~/.cache/mjx_mips/jax). Entries are keyed by the program, the jaxlib version and the device,
    so one folder serves every machine and version; every program is written (CACHE_SETTINGS).
    -> the folder used.
    """
    import os

    if path is None:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        path = os.environ.get("MJX_MIPS_CACHE") or os.path.join(base, "mjx_mips", "jax")
    jax.config.update("jax_compilation_cache_dir", path)
    for name, value in CACHE_SETTINGS.items():
        jax.config.update(name, value)
    return path


def versions() -> dict:
    """Versions and device a measurement was made with: jax, jaxlib, mujoco, mujoco-mjx, warp-lang,
    mujoco-warp, device."""
    import importlib.metadata as md

    import jaxlib

    def version(dist: str) -> str | None:
        try:
            return md.version(dist)
        except md.PackageNotFoundError:
            return None

    dev = jax.devices()[0]
    return {
        "jax": jax.__version__,
        "jaxlib": jaxlib.__version__,
        "mujoco": version("mujoco"),
        "mujoco_mjx": version("mujoco-mjx"),
        "warp_lang": version("warp-lang"),
        "mujoco_warp": version("mujoco-warp"),
        "device": f"{dev.device_kind} ({dev.platform})",
        "n_devices": jax.device_count(),
    }
