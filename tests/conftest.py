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
