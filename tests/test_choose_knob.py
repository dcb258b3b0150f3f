"""The tuning rule (results/gpu_sweep.md, "Tuned where compared"), as sweeps/choose_knob.py applies it: best mean, ties by
overlapping 95% Student-t CIs, the incumbent kept when tied, one value across tasks when one is a
contender everywhere. The fixture's CIs are computed here in closed form (two seeds: the t
quantile with 1 degree of freedom is tan(0.475 pi)), independently of SciPy."""
import json
import math

import pytest
import yaml

from mjx_mips.analysis import knob_choice
from mjx_mips.commands import choose_knob

T_975_DF1 = math.tan(math.pi * 0.475)  # 12.706


def _write_run(root, task, label, seed, final_reward):
    folder = root / task / label / f"seed{seed}"
    folder.mkdir(parents=True)
    rows = [{"iteration": i, "rollouts": 8 * (i + 1), "mean_traj_reward": r, "success_rate": 0.5}
            for i, r in enumerate([-1.0, final_reward])]
    (folder / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    (folder / "config.yaml").write_text(yaml.safe_dump({"task": task, "seed": seed, "batch": 8, "method": {"name": "pi2"}}))


def _half_width(a, b):
    """95% CI half-width of two values: t(0.975, 1) * sample std / sqrt(2) = t * |a - b| / 2."""
    return T_975_DF1 * abs(a - b) / 2


def test_contenders_are_the_values_whose_ci_reaches_the_best():
    score = {"h3": (-0.5, 0.1), "h10": (-0.3, 0.05), "h30": (-0.36, 0.02), "h100": (-0.2, 0.05)}
    # best h100: its CI reaches down to -0.25; h10's reaches up to -0.25 (tied), h30's to -0.34
    best, tied = knob_choice.contenders(score)
    assert best == "h100" and tied == {"h100", "h10"}
    assert knob_choice.choose(score, "h10") == "h10"  # the incumbent is tied: kept
    assert knob_choice.choose(score, "h30") == "h100"  # not tied: the best


def test_one_value_across_tasks_when_one_is_a_contender_everywhere():
    a = {"h3": (-0.1, 0.01), "h10": (-0.5, 0.01), "h30": (-0.105, 0.01)}
    b = {"h3": (-0.5, 0.01), "h10": (-0.6, 0.01), "h30": (-0.2, 0.01)}
    assert knob_choice.choose_across({"a": a, "b": b}, "h10") == {"a": "h30", "b": "h30"}
    c = {"h3": (-0.1, 0.01), "h10": (-0.5, 0.01), "h30": (-0.9, 0.01)}
    assert knob_choice.choose_across({"a": a, "c": c}, "h10") == {"a": "h3", "c": "h3"}  # h3 best on both
    d = {"h3": (-0.9, 0.01), "h10": (-0.1, 0.01), "h30": (-0.9, 0.01)}
    assert knob_choice.choose_across({"c": c, "d": d}, "h30") == {"c": "h3", "d": "h10"}  # none shared


def test_the_report_applies_the_rule_to_run_folders(tmp_path):
    finals = {"pi2-h3": (-0.50, -0.52), "pi2-h10": (-0.30, -0.34), "pi2-h30": (-0.20, -0.22)}
    for label, rewards in finals.items():
        for seed, r in enumerate(rewards):
            _write_run(tmp_path, "toy", label, seed, r)
    # best h30: -0.21 ± 12.7 * 0.01 = -0.21 ± 0.127, down to -0.337; h10: -0.32 ± 0.254 (tied);
    # h3: -0.51 ± 0.127, up to -0.383 (not tied)
    assert -0.21 - _half_width(-0.20, -0.22) < -0.32 + _half_width(-0.30, -0.34)
    assert -0.51 + _half_width(-0.50, -0.52) < -0.21 - _half_width(-0.20, -0.22)
    assert choose_knob.main(["--root", str(tmp_path), "--knobs", "pi2-h=10", "--at", "2", "--out", str(tmp_path / "t.md")]) == 0
    text = (tmp_path / "t.md").read_text()
    assert "| 30 | 2 | -0.21 ± 0.13 |" in text and "best" in text.split("| 30 |")[1].splitlines()[0]
    assert "tied (incumbent)" in text.split("| 10 |")[1].splitlines()[0]
    assert text.split("| 3 |")[1].splitlines()[0].endswith("|  |")  # neither best nor tied
    assert "Chosen on toy alone: 10." in text


def test_a_diverged_seed_is_refused_not_ranked(tmp_path, capsys):
    _write_run(tmp_path, "toy", "pi2-h10", 0, -0.3)
    _write_run(tmp_path, "toy", "pi2-h10", 1, float("nan"))
    assert choose_knob.main(["--root", str(tmp_path), "--knobs", "pi2-h=10", "--at", "2"]) == 2
    assert "pi2-h10: mean_traj_reward after 2 iterations is not finite" in capsys.readouterr().err


@pytest.mark.parametrize("argv, message", [
    (["--knobs", "cmaes-std_init=1.0"], "--knobs cmaes-std_init=...: no label starts with 'cmaes-std_init'"),
    (["--knobs", "pi2-h=7"], "--knobs pi2-h=7: no run labelled 'pi2-h7' on every task"),
    (["--knobs", "pi2-h"], "--knobs 'pi2-h': expected <label prefix>=<incumbent value>"),
    (["--knobs", "pi2-h=10,"], "--knobs 'pi2-h=10,': expected"),
    (["--knobs", "pi2-h=10", "--at", "0"], "error: argument --at: 0 must be >= 1"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, argv, message):
    _write_run(tmp_path, "toy", "pi2-h10", 0, -0.3)
    assert choose_knob.main(["--root", str(tmp_path), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
