"""Behaviour is pinned: 3 iterations of every method variant on synthetic and viapoint (T = 20)
give the metrics of tests/fixtures/behaviour.json, made before the architecture change (at
commit 4210794, whose `import mjx_mips` put --xla_cpu_use_fusion_emitters=false into XLA_FLAGS).

The cases run in a fresh interpreter under that same XLA setting wherever the installed jaxlib
accepts it (jaxlib 0.10; 0.11 aborts on it, see mjx_mips/backend.py): the setting also changes
how XLA compiles eager, op-by-op work such as synthetic's initial ProMP fit, which now runs
without it. Where the fixture's platform is this one (same jaxlib, same CPU model) the metrics
must be equal bit for bit: same code, same inputs, same compiler. Elsewhere XLA may vectorise
reductions in another order, and rank-based statistics (equal-frequency MI, REPS, CMA-ES's
ranking) turn a last-bit difference into another sample ordering, so no tolerance bounds later
iterations. There the check is the first iteration's statistics of the initial distribution's
samples, which no ranking touches: sums over K = 16-32 float32 rewards, each a 20-step MJX
simulation that agrees with float64 MuJoCo to 1e-4 rad (tests/test_rollout.py), so rtol 1e-4.

Regenerate (after an intended change of behaviour, saying why in the commit):
    python tests/test_behaviour.py tests/fixtures/behaviour.json
"""
import dataclasses
import json
import os
import pathlib
import platform
import subprocess
import sys

import jax
import jaxlib
import numpy as np
import pytest

from mjx_mips import backend
from mjx_mips.methods import get_method
from mjx_mips.mi import MISettings
from mjx_mips.search import iteration_key, make_search
from tasks import get_task

FIXTURE = pathlib.Path(__file__).resolve().parent / "fixtures" / "behaviour.json"
RANK_FREE = ("mean_reward", "best_reward", "success_rate", "n_diverged")


def cpu_model() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def run_case(task_name: str, batch: int, method: dict, n_bins: int, horizon: int, iterations: int) -> dict:
    """The metrics rows and final mean / diag(Sigma_w) of one case, phases jitted as the runner does."""
    task = dataclasses.replace(get_task(task_name), horizon=horizon)
    method = dict(method)
    cls = get_method(method.pop("name"))
    params = cls.Params(**{("h" if k == "pi2_h" else k): v for k, v in method.items()})
    search = make_search(task, cls(params, batch, task.n_weights), MISettings(n_bins=n_bins))
    rp, up, ep = backend.jit(search.rollout_phase), backend.jit(search.update_phase), backend.jit(search.evaluate_phase)
    state, key, rows = search.init(), jax.random.PRNGKey(0), []
    for i in range(iterations):
        W, ro, state = rp(state, iteration_key(key, i))
        state, m = up(state, W, ro)
        m = m | ep(state)
        rows.append({k: float(np.asarray(v)) for k, v in sorted(m.items())})
    return {"rows": rows, "mu_w": [float(x) for x in np.asarray(state.promp.mu_w)],
            "Sigma_w_diag": [float(x) for x in np.diag(np.asarray(state.promp.Sigma_w))]}


FIX = json.loads(FIXTURE.read_text())
SAME_PLATFORM = FIX["jaxlib"] == jaxlib.__version__ and FIX["cpu"] == cpu_model() and jax.default_backend() == "cpu"


def _case_id(case):
    return f"{case['task']}-" + "-".join(str(v) for v in case["method"].values())


def run_all() -> list[dict]:
    return [run_case(c["task"], c["batch"], c["method"], c["n_bins"], FIX["horizon"], FIX["iterations"]) for c in FIX["cases"]]


@pytest.fixture(scope="module")
def results():
    """Every case, in a fresh interpreter under the fixture's XLA setting where this jaxlib takes it."""
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    if backend.compiler_options():  # this jaxlib knows the option the fixture was made with
        env["XLA_FLAGS"] = " ".join(f"--{k}={str(v).lower()}" for k, v in backend.CPU_COMPILER_OPTIONS.items())
    r = subprocess.run([sys.executable, __file__, "--print"], capture_output=True, text=True, env=env, timeout=1800)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.splitlines()[-1])


@pytest.mark.parametrize("index", range(len(FIX["cases"])), ids=[_case_id(c) for c in FIX["cases"]])
def test_metrics_match_the_fixture(results, index):
    case, got = FIX["cases"][index], results[index]
    if SAME_PLATFORM:
        assert got["rows"] == case["rows"]
        assert got["mu_w"] == case["mu_w"] and got["Sigma_w_diag"] == case["Sigma_w_diag"]
    else:
        for k in RANK_FREE:
            np.testing.assert_allclose(got["rows"][0][k], case["rows"][0][k], rtol=1e-4, err_msg=k)
    assert set(got["rows"][0]) == set(case["rows"][0])  # the same metrics, no more, no fewer


def regenerate(path: str) -> None:
    import time

    out = {k: FIX[k] for k in ("horizon", "iterations")} | {
        "made_by": "python tests/test_behaviour.py (run_case, the phases jitted as the runner does)",
        "jaxlib": jaxlib.__version__, "cpu": cpu_model(), "date": time.strftime("%Y-%m-%d"), "cases": []}
    for case, got in zip(FIX["cases"], run_all()):
        out["cases"].append({k: case[k] for k in ("task", "batch", "n_bins", "method")} | got)
    pathlib.Path(path).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    if sys.argv[1] == "--print":
        print(json.dumps(run_all()))
    else:
        regenerate(sys.argv[1])
