"""Behaviour is pinned: 3 iterations of every method variant on synthetic and viapoint (T = 20)
give the metrics of tests/fixtures/behaviour.json.

History: the fixture was first made at commit 4210794, before the architecture change, and the
refactored code (1846c73) reproduced it bit for bit under the XLA setting it was made with. It
was then remade once, on purpose, when the mean trajectory came to be simulated as one more row
of the batch (it is now the mean of the distribution the batch is sampled from) and the rollout
became three programs with the physics shared between tasks (the commit says so).

Where the fixture's platform is this one (same jaxlib, same CPU model) the metrics must be equal
bit for bit: same code, same inputs, same compiler. Elsewhere XLA may vectorise reductions in
another order, and rank-based statistics (equal-frequency MI, REPS, CMA-ES's ranking) turn a
last-bit difference into another sample ordering, so no tolerance bounds later iterations.
There the check is the first iteration's statistics of the initial distribution's samples,
which neither a ranking nor a threshold (success) touches: the mean and best of K = 16-32 float32
rewards, each a 20-step MJX simulation that agrees with float64 MuJoCo to 1e-4 rad
(tests/test_rollout.py), so to 1e-4 relative or 1e-4 in the reward's unit (m; best_reward is a
distance near 0, a small difference of O(1) positions). Seen: 1.8e-5 on synthetic, jaxlib 0.11.

Regenerate (after an intended change of behaviour, saying why in the commit):
    python tests/test_behaviour.py tests/fixtures/behaviour.json
"""
import dataclasses
import functools
import json
import pathlib
import platform
import sys

import jax
import jaxlib
import numpy as np
import pytest

from mjx_mips.methods import get_method
from mjx_mips.mi import MISettings
from mjx_mips.search import iteration_key, make_search
from mjx_mips.tasks import get_task

FIXTURE = pathlib.Path(__file__).resolve().parent / "fixtures" / "behaviour.json"
RANK_FREE = ("mean_reward", "best_reward", "n_diverged")


def cpu_model() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def run_case(task_name: str, batch: int, method: dict, n_bins: int, horizon: int, iterations: int) -> dict:
    """The metrics rows and final mean / diag(Sigma_w) of one case, the phases run as the runner runs them."""
    task = dataclasses.replace(get_task(task_name), horizon=horizon)
    method = dict(method)
    cls = get_method(method.pop("name"))
    params = cls.Params(**{("h" if k == "pi2_h" else k): v for k, v in method.items()})
    search = make_search(task, cls(params, batch, task.n_weights), MISettings(n_bins=n_bins))
    update = search.update_phase
    state, key, rows = search.init(), jax.random.PRNGKey(0), []
    for i in range(iterations):
        W, ro, state, evaluation = search.rollout_phase(state, iteration_key(key, i))
        state, m = update(state, W, ro)
        rows.append({k: float(np.asarray(v)) for k, v in sorted((m | evaluation).items())})
    return {"rows": rows, "mu_w": [float(x) for x in np.asarray(state.promp.mu_w)],
            "Sigma_w_diag": [float(x) for x in np.diag(np.asarray(state.promp.Sigma_w))]}


FIX = json.loads(FIXTURE.read_text())
SAME_PLATFORM = FIX["jaxlib"] == jaxlib.__version__ and FIX["cpu"] == cpu_model() and jax.default_backend() == "cpu"


def _case_id(case):
    return f"{case['task']}-" + "-".join(str(v) for v in case["method"].values())


def run_all() -> list[dict]:
    return [run_case(c["task"], c["batch"], c["method"], c["n_bins"], FIX["horizon"], FIX["iterations"]) for c in FIX["cases"]]


@functools.lru_cache(maxsize=None)
def result(index: int) -> dict:
    c = FIX["cases"][index]
    return run_case(c["task"], c["batch"], c["method"], c["n_bins"], FIX["horizon"], FIX["iterations"])


# The fast tier pins the paper's method and PI2 on the physics-free task; the full tier every case.
FAST = ("synthetic-mi_em", "synthetic-pi2")
CASES = [pytest.param(i, id=_case_id(c), marks=() if _case_id(c) in FAST else pytest.mark.slow)
         for i, c in enumerate(FIX["cases"])]


@pytest.mark.parametrize("index", CASES)
def test_metrics_match_the_fixture(index):
    case, got = FIX["cases"][index], result(index)
    if SAME_PLATFORM:
        assert got["rows"] == case["rows"]
        assert got["mu_w"] == case["mu_w"] and got["Sigma_w_diag"] == case["Sigma_w_diag"]
    else:
        for k in RANK_FREE:
            np.testing.assert_allclose(got["rows"][0][k], case["rows"][0][k], rtol=1e-4, atol=1e-4, err_msg=k)
    assert set(got["rows"][0]) == set(case["rows"][0])  # the same metrics, no more, no fewer


def regenerate(path: str) -> None:
    import time

    out = {k: FIX[k] for k in ("horizon", "iterations")} | {
        "made_by": "python tests/test_behaviour.py (run_case: the phases run as the runner runs them)",
        "jaxlib": jaxlib.__version__, "cpu": cpu_model(), "date": time.strftime("%Y-%m-%d"), "cases": []}
    for case, got in zip(FIX["cases"], run_all()):
        out["cases"].append({k: case[k] for k in ("task", "batch", "n_bins", "method")} | got)
    pathlib.Path(path).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    regenerate(sys.argv[1])
