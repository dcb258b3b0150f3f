"""The answer of the MI-weighting study (mjx_mips/analysis/mi_weighting.py): the counts, verdicts
and the control chosen, on metrics made up here, checked by hand against the rules of
results/mi_weighting.md."""
import numpy as np
import pandas as pd
import pytest

from mjx_mips.analysis import mi_weighting as mw


def _switch_rows(label, task, S, first_success_after, horizon):
    """Rows of one label: seed k's mean first succeeds first_success_after[k] iterations into the
    switch (1 = the first batch scored with the goal; None: never), then stays."""
    rows = []
    for seed, n in enumerate(first_success_after):
        for i in range(S + horizon):
            ok = i < S or (n is not None and i >= S + n - 1)
            rows.append({"task": task, "label": label, "seed": seed, "iteration": i, "mean_traj_success": float(ok)})
    return rows


def _fixed_rows(label, task, first_mean_success, final_success, iterations=40):
    rows = []
    for seed, (n, s) in enumerate(zip(first_mean_success, final_success)):
        for i in range(iterations):
            rows.append({"task": task, "label": label, "seed": seed, "iteration": i,
                         "mean_traj_success": float(n is not None and i >= n - 1), "success_rate": s if i == iterations - 1 else 0.0})
    return rows


def test_resuccess_within_15_counts_from_the_switch_and_censors_never():
    df = pd.DataFrame(_switch_rows("a", "viapoint_switch100", 100, [1, 15, 16, None], horizon=100))
    r = mw.late_switch(df)["a"][100]
    assert r.within == 2 and r.horizon == 100 and r.n == 4
    np.testing.assert_array_equal(np.isnan(r.iterations), [False, False, False, True])
    assert r.mean[0] == pytest.approx((1 + 15 + 16 + 101) / 4)


def test_fixed_cost_ratio_is_to_the_reference_and_never_counts_as_iterations_plus_one():
    df = pd.DataFrame(_fixed_rows("reward_em", "viapoint", [8, 8], [1.0, 1.0]) + _fixed_rows("m", "viapoint", [12, None], [0.9, 0.8]))
    c = mw.fixed_cost(df)
    assert c["m"]["viapoint"].iterations[0] == pytest.approx((12 + 41) / 2)
    assert c["m"]["viapoint"].ratio == pytest.approx(26.5 / 8) and c["m"]["viapoint"].success[0] == pytest.approx(0.85)
    assert c["reward_em"]["viapoint"].ratio == 1.0


def _study(labels):
    """labels: {label: (seed counts at S=100 and 200 of first re-success, fixed (first mean success, final success) per seed)}"""
    sw, fx = [], []
    for label, (after, first, final) in labels.items():
        for S in (100, 200):
            sw += _switch_rows(label, f"viapoint_switch{S}", S, after, horizon=30)
        for task in ("viapoint", "reach7"):
            fx += _fixed_rows(label, task, first, final)
    return mw.late_switch(pd.DataFrame(sw)), mw.fixed_cost(pd.DataFrame(fx))


def test_verdicts_and_the_control_chosen_follow_the_written_rules():
    ten = lambda n_ok, n=5: [n] * n_ok + [None] * (10 - n_ok)  # noqa: E731
    switch, fixed = _study({
        "reward_em": (ten(1), [8] * 5, [1.0] * 5),
        "mi_em_cond": (ten(9), [9] * 5, [0.95] * 5),                  # both: 9/10 and 9/8 <= 1.5
        "reward_em-min_std0.3": (ten(10), [8] * 5, [0.5] * 5),        # switch yes, samples 50%: no
        "reward_em-min_std0.1": (ten(4), [8] * 5, [0.92] * 5),        # fixed yes, switch no
        "reward_em-min_std0.03": (ten(2), [8] * 5, [1.0] * 5),
        "mi_em_mix-const0.5": (ten(10), [13] * 5, [1.0] * 5),         # 13/8 > 1.5: fixed no
    })
    rows = {r.label: r for r in mw.verdicts(switch, fixed, tasks=("viapoint", "reach7"))}
    assert rows["mi_em_cond"].front and rows["mi_em_cond"].switch_ok and rows["mi_em_cond"].fixed_ok
    assert rows["reward_em-min_std0.3"].switch_ok and not rows["reward_em-min_std0.3"].fixed_ok
    assert not rows["reward_em"].switch_ok and rows["reward_em"].fixed_ok
    assert not rows["mi_em_mix-const0.5"].fixed_ok
    chosen = mw.chosen_controls(list(rows.values()))
    # among the floor's values that meet the fixed tasks (0.1, 0.03), the most re-successes: 0.1
    assert chosen["reward_em with an exploration floor"] == ("reward_em-min_std0.1", True)
    # no value of the constant mixing meets the fixed tasks: the most re-successes, flagged
    assert chosen["the mixing without MI"] == ("mi_em_mix-const0.5", False)
    text = mw.conclusion(list(rows.values()), chosen)
    assert text.startswith("**The MI weighting pays**: mi_em_cond reaches the target and no control value does.")
    table = mw.answer_table(list(rows.values()), chosen)
    assert "| mi_em_cond | 9/10 (" in table and table.count("\n") == 2 + len(rows) - 1
    glance = mw.glance_table(list(rows.values()), chosen, tasks=("viapoint", "reach7"), order=["mi_em_cond", "reward_em"])
    lines = glance.splitlines()
    assert lines[2].startswith("| mi_em_cond | 9/10 (") and lines[2].endswith("| **yes** |")
    assert lines[3].startswith("| reward_em | **1/10** (") and "| no: the switch |" in lines[3]
    # 13 iterations against the reference's 8 is 1.62x: in bold, and so is the fixed-task verdict
    assert "100% / 13 (**1.62x**)" in glance and "| no: the fixed tasks |" in glance
    assert "reward_em-min_std0.1 (reward_em with an exploration floor: the control compared)" in glance


def test_a_label_without_a_switch_run_is_not_judged_on_it():
    switch, fixed = _study({"reward_em": ([5] * 10, [8] * 5, [1.0] * 5)})
    del switch["reward_em"][200]
    (r,) = mw.verdicts(switch, fixed, tasks=("viapoint", "reach7"))
    assert r.switch_ok is None and r.fixed_ok and not r.front


def test_every_control_value_is_judged_and_one_failing_part_is_a_no():
    switch, fixed = _study({"reward_em": ([5] * 10, [8] * 5, [1.0] * 5),
                            "reward_em-min_std0.3": ([5] * 10, [8] * 5, [0.5] * 5)})
    del switch["reward_em-min_std0.3"]  # a value screened out on a fixed task, never run on the switch
    del fixed["reward_em"]["reach7"]
    rows = {r.label: r for r in mw.verdicts(switch, fixed, tasks=("viapoint", "reach7"))}
    assert rows["reward_em-min_std0.3"].switch_ok is None and rows["reward_em-min_std0.3"].fixed_ok is False
    assert rows["reward_em"].fixed_ok is None  # what was run passes, reach7 was not run
    table = mw.answer_table(list(rows.values()), {})
    assert "| reward_em-min_std0.3 | - | - | 50% (" in table


def test_a_family_run_at_one_switch_only_is_compared_there():
    """Values failing the fixed tasks need not run at both switches: the rule's pick then compares
    the re-successes at the switch they were run at."""
    switch, fixed = _study({"reward_em": ([5] * 10, [8] * 5, [1.0] * 5),
                            "mi_em_mix-const0.5": ([5] * 3 + [None] * 7, [13] * 5, [1.0] * 5),
                            "mi_em_mix-const0.75": ([5] * 6 + [None] * 4, [13] * 5, [1.0] * 5)})
    for label in ("mi_em_mix-const0.5", "mi_em_mix-const0.75"):
        del switch[label][200]
    rows = mw.verdicts(switch, fixed, tasks=("viapoint", "reach7"))
    assert mw.chosen_controls(rows)["the mixing without MI"] == ("mi_em_mix-const0.75", False)


def test_runs_still_being_written_are_left_out():
    from mjx_mips.experiment.results import finished_only

    rows = [{"task": "t", "label": "a", "seed": s, "iteration": i, "iterations": 5} for s, n in ((0, 5), (1, 3)) for i in range(n)]
    kept = finished_only(pd.DataFrame(rows))
    assert sorted(set(kept.seed)) == [0] and len(kept) == 5
