"""sweeps/switch_timing.py: the re-success counts and the gain statistics, against numbers worked out
by hand on a tiny synthetic table (no simulation)."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from mjx_mips.analysis import switch_timing as st


def _runs(task: str, switch: int, n_iter: int, hits: dict) -> pd.DataFrame:
    """hits: {label: [first iteration (absolute) with mean_traj_success = 1 from the switch on, or None]}.
    Every run also succeeds at iteration 0 (before the switch), which must not count; the samples'
    success_rate is 0.6 from the same iteration on, 0.4 before it."""
    rows = []
    for label, firsts in hits.items():
        for seed, first in enumerate(firsts):
            for i in range(n_iter):
                ok = i == 0 or (first is not None and i >= first)
                rows.append({"task": task, "label": label, "seed": seed, "iteration": i, "rollouts": (i + 1) * 8, "batch": 8,
                             "mean_traj_success": float(ok), "success_rate": 0.6 if ok else 0.4})
    return pd.DataFrame(rows)


def test_resuccess_counts_from_the_switch_and_marks_never():
    df = _runs("t", 2, 6, {"ref": [3, 4, 5], "m": [2, 2, None]})
    per = st.resuccess(df, 2, "mean_traj_success", 1.0)
    np.testing.assert_array_equal(per["ref"][0], [2.0, 3.0, 4.0])  # iteration 3 is the 2nd after the switch
    assert per["m"][0][:2].tolist() == [1.0, 1.0] and math.isnan(per["m"][0][2])  # 1: the switch batch succeeds
    assert per["ref"][1] == per["m"][1] == 4  # iterations 2..5 run after the switch


def test_censored_counts_never_as_horizon_plus_one():
    v, n = st.censored([1.0, math.nan, 3.0], 4)
    np.testing.assert_array_equal(v, [1.0, 5.0, 3.0])
    assert n == 1


def test_welch_difference_by_hand():
    # a = 2, 3, 4 (mean 3, var 1), b = 1, 1, 5 (mean 7/3, var 16/3): se^2 = 1/3 + 16/9 = 19/9,
    # Welch-Satterthwaite dof = (19/9)^2 / ((1/3)^2 / 2 + (16/9)^2 / 2) = 722/265
    d, h = st.welch_diff([2, 3, 4], [1, 1, 5])
    assert d == pytest.approx(2 / 3)
    assert h == pytest.approx(stats.t.ppf(0.975, 722 / 265) * math.sqrt(19 / 9))
    assert st.welch_diff([2, 2], [1, 1]) == (1.0, 0.0)  # no spread: no width
    assert math.isnan(st.welch_diff([2], [1, 3])[1])  # one value: no interval


def test_gains_of_a_method_over_the_reference():
    df = _runs("t", 2, 6, {"ref": [3, 4, 5], "m": [2, 2, None]})
    g = st.gains(df, 2, "ref", "mean_traj_success", 1.0)
    # m's never-seed counts as 4 + 1 = 5: m = 1, 1, 5 against ref = 2, 3, 4, as above
    assert g["m"]["gain"][0] == pytest.approx(2 / 3)
    assert g["m"]["gain"][1] == pytest.approx(stats.t.ppf(0.975, 722 / 265) * math.sqrt(19 / 9))
    assert g["m"]["never"] == 1 and g["m"]["censored_gain"]
    assert g["m"]["mean"][0] == pytest.approx(7 / 3)
    assert g["m"]["mean"][1] == pytest.approx(stats.t.ppf(0.975, 2) * math.sqrt(16 / 3) / math.sqrt(3))
    assert g["ref"]["gain"] is None and not g["ref"]["censored_gain"]  # the reference has no gain over itself
    # the samples' threshold (success_rate >= 0.5) gives the same counts here
    assert st.gains(df, 2, "ref", "success_rate", 0.5)["m"]["gain"][0] == pytest.approx(2 / 3)
    with pytest.raises(KeyError, match="reference"):
        st.gains(df, 2, "nobody", "success_rate", 0.5)


def test_tables_read_the_switch_from_the_registered_task_and_count_rollouts():
    S = st.switch_of("viapoint_switch")
    assert S == 20 and st.switch_of("viapoint_switch50") == 50 and st.switch_of("viapoint") is None
    df = _runs("viapoint_switch", S, S + 4, {"reward_em": [S + 1, S + 1], "m": [S, S]})
    md, data = st.tables(df, "reward_em", {})
    assert data[("viapoint_switch", "m")]["mean"]["gain"] == (1.0, 0.0)  # 2 - 1 iterations
    row = next(line for line in md.splitlines() if line.startswith("| m |"))
    assert "| 1 ± 0 (2/2) | 8 ± 0 | 1 ± 0 |" in row  # 1 iteration, 8 rollouts (K = 8), a gain of 1
    assert "(reference)" in next(line for line in md.splitlines() if line.startswith("| reward_em |"))


def test_the_switch_checkpoint_is_the_runs_kept_one_else_the_caught_one(tmp_path):
    switch_checkpoint = st.switch_checkpoint
    run, caught = tmp_path / "run" / "seed0", tmp_path / "caught" / "seed0.npz"
    assert switch_checkpoint(run, caught, 50) is None
    caught.parent.mkdir(parents=True)
    caught.write_bytes(b"")
    assert switch_checkpoint(run, caught, 50) == caught
    (run / "checkpoints").mkdir(parents=True)
    (run / "checkpoints" / "it00040.npz").write_bytes(b"")
    assert switch_checkpoint(run, caught, 50) == caught  # kept, but not at the switch
    (run / "checkpoints" / "it00050.npz").write_bytes(b"")
    assert switch_checkpoint(run, caught, 50) == run / "checkpoints" / "it00050.npz"
