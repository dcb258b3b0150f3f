"""Sharding the K rollouts over devices: 4 CPU devices (XLA's host-platform device count) give
the same search as one, and a K that does not split is refused clearly.

The device count is fixed when XLA starts, so the 4-device half runs in a subprocess.

Tolerances. Sharding changes only the order of the float32 sums over K (REPS, MI's trace factor,
the EM's sums); each row's rollout is the same arithmetic. So the samples' returns agree to
float32 rounding of a T-term sum (rtol 1e-5), and one update from the same batch gives a mean
that each of the two float32 computations holds to 1e-4 of its largest entry of the float64
truth (the bound tests/test_em.py establishes for em_step), hence within 2e-4 of each other.
Later iterations sample from these slightly different distributions, and rank-based weights
(MI bins, REPS) turn that into other samples, so those are only checked to run, finite.
"""
import json
import os
import pathlib
import subprocess
import sys

import jax
import numpy as np
import pytest

from conftest import CACHE
from mjx_mips.search import batch_sharding

ROOT = pathlib.Path(__file__).resolve().parent.parent

SCRIPT = r"""
import dataclasses, json, sys
import jax, numpy as np
jax.config.update("jax_compilation_cache_dir", sys.argv[1])
jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
from mjx_mips import backend
from mjx_mips.methods import make_method
from mjx_mips.mi import MISettings
from mjx_mips.search import iteration_key, make_search
from mjx_mips.tasks import get_task

assert len(jax.devices()) == 4, jax.devices()
out = {}
for name, chunk in (("synthetic", None), ("viapoint", None), ("viapoint", 8)):
    task = get_task(name)
    if task.physics:
        task = dataclasses.replace(task, horizon=12)
    res = {}
    for shard in (False, True):
        search = make_search(task, make_method("mi_em", 16, task.n_weights), MISettings(n_bins=4), chunk_size=chunk, shard=shard)
        state0 = search.init()
        W, ro, state, _ = search.rollout_phase(state0, iteration_key(jax.random.PRNGKey(0), 0))
        one, _ = search.update_phase(state, W, ro)
        step = backend.jit(search.iteration)
        rows = []
        for i in range(3):
            state, m = step(state, iteration_key(jax.random.PRNGKey(0), i))
            rows.append({k: float(v) for k, v in m.items()})
        res["four" if shard else "one"] = {
            "returns": np.asarray(ro.returns).tolist(), "mu_w": np.asarray(one.promp.mu_w).tolist(),
            "rows": rows, "n_shards": len(ro.q.sharding.device_set)}
    out[f"{name}/{chunk}"] = res
try:
    make_search(get_task("synthetic"), make_method("mi_em", 18, 20), shard=True)
except ValueError as e:
    out["refused"] = str(e)
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def four_devices():
    """The 4-device half, in one process (XLA fixes its device count when it starts)."""
    env = dict(os.environ, JAX_PLATFORMS="cpu", XLA_FLAGS="--xla_force_host_platform_device_count=4")
    r = subprocess.run([sys.executable, "-c", SCRIPT, str(CACHE)], capture_output=True, text=True, env=env, cwd=ROOT, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


@pytest.mark.slow
@pytest.mark.parametrize("case", ["synthetic/None", "viapoint/None", "viapoint/8"])
def test_four_devices_match_one(four_devices, case):
    one, four = four_devices[case]["one"], four_devices[case]["four"]
    assert one["n_shards"] == 1 and four["n_shards"] == 4  # the rollouts really were split
    np.testing.assert_allclose(four["returns"], one["returns"], rtol=1e-5)
    mu = np.asarray(one["mu_w"])
    np.testing.assert_allclose(four["mu_w"], mu, atol=2e-4 * np.abs(mu).max())
    for a, b in zip(one["rows"], four["rows"]):
        assert a.keys() == b.keys() and all(np.isfinite(list(b.values())))


@pytest.mark.slow
def test_uneven_batch_is_refused(four_devices):
    assert four_devices["refused"] == "batch=18 does not split over the 4 devices: use a multiple of 4"


def test_one_device_needs_no_sharding():
    assert batch_sharding(16, jax.devices()[:1]) is None
