"""sweeps/blend_step.py: the reference fit it compares the blend's step with is the reference
method's update (reward_em, a class of its own) of the same samples, bad input is one line, and
search.seed_of (which it slices seeds with) takes one seed."""
from __future__ import annotations

import jax
import numpy as np
import pytest

from mjx_mips.analysis.blend_step import reference_fit_of
from mjx_mips.commands import blend_step
from mjx_mips.methods import make_method
from mjx_mips.mi import MISettings
from mjx_mips.search import batch_of, iteration_key, make_search, seed_of
from mjx_mips.tasks import get_task


@pytest.mark.slow
def test_the_reference_fit_of_the_blend_is_reward_ems_update_of_the_same_batch():
    task, K, mi = get_task("synthetic"), 64, MISettings(n_bins=6)
    blend = make_method("mi_em_blend", K, task.n_weights)
    search = make_search(task, blend, mi)
    state = search.init()
    W, ro, state, _ = search.rollout_phase(state, iteration_key(jax.random.PRNGKey(3), 0))
    fitted, _ = reference_fit_of(blend).tell(state, batch_of(ro, W, "desired", mi))
    want, _ = make_search(task, make_method("reward_em", K, task.n_weights), mi).update_phase(state, W, ro)
    blended, _ = search.update_phase(state, W, ro)
    for got, ref in ((fitted.promp.mu_w, want.promp.mu_w), (fitted.promp.Sigma_w, want.promp.Sigma_w)):
        # the same float32 sums, eager here and jit-fused there: they may differ by about K * eps32
        # of the largest entry (the order of K terms), not more
        bound = 2 * K * float(np.finfo(np.float32).eps) * float(np.abs(ref).max())
        np.testing.assert_allclose(np.asarray(got), np.asarray(ref), rtol=0, atol=bound)
    # and it is not the blend's own update (which keeps the uninformative timesteps)
    assert np.abs(np.asarray(blended.promp.Sigma_w) - np.asarray(want.promp.Sigma_w)).max() > 1e-3 * float(np.abs(want.promp.Sigma_w).max())


def test_seed_of_takes_one_seed_of_a_stacked_tree_and_leaves_a_single_one():
    tree = {"a": np.arange(6).reshape(3, 2), "b": np.arange(3)}
    part = seed_of(tree, 1, 3)
    assert part["a"].tolist() == [2, 3] and part["b"] == 1
    assert seed_of(tree, 0, 1) is tree


def test_no_blend_runs_under_the_root_is_one_line_and_status_2(tmp_path, capsys):
    assert blend_step.main(["--root", str(tmp_path), "--out", str(tmp_path / "out.md")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"error: --label='mi_em_blend': no runs of a switch task with that label under {tmp_path}"]
    assert not (tmp_path / "out.md").exists()


def test_a_batch_unlike_its_log_is_one_line_and_status_2(tmp_path, capsys, monkeypatch):
    """first_step's ValueErrors (a checkpoint not at the switch, a re-simulated batch whose mean
    trajectory's reward is not the logged one, a label that is not mi_em_blend) end the command in
    one line, status 2, nothing written; the re-simulation itself is test_switch_timing's."""
    import pandas as pd

    rows = pd.DataFrame({"task": ["viapoint_switch"], "label": ["mi_em_blend"], "seed": [0], "iteration": [0]})
    monkeypatch.setattr(blend_step, "switch_runs", lambda root: rows)

    def unlike(*args):
        raise ValueError("viapoint_switch/mi_em_blend: re-simulated mean-trajectory rewards [-0.1] differ from the logged [-0.2]\nmore")

    monkeypatch.setattr(blend_step, "first_step", unlike)
    assert blend_step.main(["--root", str(tmp_path), "--out", str(tmp_path / "out.md")]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        "error: viapoint_switch/mi_em_blend: re-simulated mean-trajectory rewards [-0.1] differ from the logged [-0.2]"]
    assert not (tmp_path / "out.md").exists()
