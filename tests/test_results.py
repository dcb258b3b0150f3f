"""A run folder as an object (results.load_run): settings, metrics and the learned ProMP, from the
current checkpoint format and from the format-1 checkpoints committed under results/."""
import json
import pathlib

import jax.numpy as jnp
import numpy as np
import pytest

from _fake_search import cli_run
from mjx_mips.episodic import evaluate
from mjx_mips.experiment.results import NotARun, load_run
from mjx_mips.promp import ProMP
from mjx_mips.tasks.synthetic import VIA

RESULTS = pathlib.Path(__file__).resolve().parent.parent / "results"


def test_a_run_loads_as_settings_metrics_and_its_learned_promp(tmp_path, capsys):
    status, lines = cli_run(capsys, "task=synthetic", "batch=16", "iterations=4", "checkpoint_every=2", "method.epsilon=0.7",
                            "progress=false", f"out={tmp_path}")  # the real search, in this process
    assert status == 0, lines
    folder = tmp_path / "synthetic" / "mi_em" / "seed0"
    run = load_run(folder)
    assert run.finished and run.iteration == 4 and isinstance(run.promp, ProMP)
    assert run.experiment.params.epsilon == 0.7 and run.experiment.run.batch == 16 and run.experiment.folder == folder
    assert list(run.metrics.iteration) == [0, 1, 2, 3] and "mean_traj_reward" in run.metrics
    # The checkpoint stores the state by name, with its format version.
    with np.load(folder / "checkpoint.npz") as z:
        assert int(z["format"]) == 3 and "state.promp.mu_w" in z.files and "state.floor_var" in z.files
    # The loaded mean is the run's final one: its reward, computed here in float64 from the basis
    # (synthetic's episode is y = phi @ w, R = -|y(t_via) - 1.2|), is the summary's, which MJX-free
    # float32 arithmetic of F = 20 terms gets to ~1e-5.
    phi = np.asarray(run.task.basis()[0], np.float64)
    want = -abs(phi[run.task.target_indices[0]] @ np.asarray(run.promp.mu_w, np.float64) - VIA)
    assert run.summary["final_distribution"]["mean_traj_reward"] == pytest.approx(want, abs=2e-5)


def test_the_checkpoints_committed_in_results_still_load():
    """Format 1 (arrays leaf0.. in tree order, no configuration): the ProMP of a committed run,
    simulated again, earns the mean-trajectory reward its summary recorded. Both are float32 MJX
    episodes of the same weights, each within 1e-4 m of float64 MuJoCo at the end effector
    (tests/test_rollout.py), and the reward is a distance (plus an effort term of ~1e-5 weight):
    they agree to 2e-4."""
    folder = RESULTS / "cpu_runs" / "viapoint" / "mi_em_blend" / "seed0"
    run = load_run(folder)
    assert run.iteration == 40 and run.finished and run.experiment.method == "mi_em_blend"
    assert run.promp.mu_w.shape == (run.task.n_weights,) and len(run.metrics) == 40
    returns, _ = evaluate(run.task, jnp.asarray(run.promp.mu_w)[None])
    assert float(returns[0]) == pytest.approx(run.summary["final_distribution"]["mean_traj_reward"], abs=2e-4)


def test_what_is_not_a_run_is_one_clear_error(tmp_path):
    with pytest.raises(NotARun, match="is not a run folder"):
        load_run(tmp_path)
    with pytest.raises(NotARun, match="not a directory"):
        load_run(tmp_path / "nothing")
    (tmp_path / "config.yaml").write_text(json.dumps({"task": "synthetic", "method": {"name": "mi_em"}}))
    with pytest.raises(NotARun, match="no checkpoint.npz"):
        load_run(tmp_path)
