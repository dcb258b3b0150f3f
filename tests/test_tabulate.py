"""The tabulate step turns a fixture of metrics files into the right numbers, through the runs'
DataFrame (mjx_mips.experiment.results)."""
import math

from _builders import write_metrics_run
from mjx_mips.analysis import learning_curves
from mjx_mips.commands import tabulate
from mjx_mips.experiment.results import iterations_to, load_runs, mean_ci

# Student-t 97.5% quantiles in closed form, independent of SciPy: for 1 degree of freedom the
# Cauchy quantile tan(pi (p - 1/2)); for 2, a sqrt(2 / (1 - a^2)) with a = 2p - 1.
T_975_DF1 = math.tan(math.pi * 0.475)
T_975_DF2 = 0.95 * math.sqrt(2.0 / (1.0 - 0.95**2))


def _fixture(tmp_path):
    # method "a": three seeds whose reward at iteration 2 is 1, 2, 3 and final success 0.2/0.6/1.0
    write_metrics_run(tmp_path, "toy", "a", 0, [0.0, 1.0, 4.0], [0.0, 0.1, 0.2])
    write_metrics_run(tmp_path, "toy", "a", 1, [0.0, 2.0, 5.0], [0.0, 0.6, 0.6])
    write_metrics_run(tmp_path, "toy", "a", 2, [0.0, 3.0, 6.0], [0.5, 0.9, 1.0])
    write_metrics_run(tmp_path, "toy", "b", 0, [-1.0, -1.0, -1.0], [0.0, 0.0, 0.0])
    return load_runs(tmp_path)


def test_load_runs_is_one_row_per_run_and_iteration(tmp_path):
    df = _fixture(tmp_path)
    assert len(df) == 4 * 3 and set(df.label) == {"a", "b"}
    assert sorted(df[df.label == "a"].seed.unique()) == [0, 1, 2]
    assert list(df.columns[:5]) == ["task", "label", "seed", "method", "iteration"]
    assert (df["method.epsilon"] == 0.5).all() and (df.batch == 8).all()  # the settings, flattened
    assert df[(df.label == "a") & (df.seed == 2) & (df.iteration == 1)].mean_traj_reward.item() == 3.0


def test_a_run_folder_whose_config_is_another_run_is_skipped_by_name(tmp_path):
    """Identity comes from config.yaml: a seed folder copied to another seed's place (or a task's
    folder renamed) is not counted as that seed, but named in a warning (strict: Damaged)."""
    import shutil
    import warnings

    import pytest

    from mjx_mips.experiment.store import Damaged

    _fixture(tmp_path)
    shutil.copytree(tmp_path / "toy" / "a" / "seed2", tmp_path / "toy" / "a" / "seed7")
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        df = load_runs(tmp_path)
    assert sorted(df[df.label == "a"].seed.unique()) == [0, 1, 2]
    (msg,) = [str(x.message) for x in w]
    assert msg == f"load_runs: skipped {tmp_path / 'toy' / 'a' / 'seed7'}: its config.yaml is the run toy/a/seed2 (its seed not the folder's: copied or renamed)"
    with pytest.raises(Damaged, match="seed7 is not a loadable run: its config.yaml is the run toy/a/seed2"):
        load_runs(tmp_path, strict=True)


def test_mean_ci_matches_student_t():
    mean, half = mean_ci([1.0, 2.0, 3.0])
    assert mean == 2.0
    assert math.isclose(half, T_975_DF2 * 1.0 / math.sqrt(3), rel_tol=1e-12)
    assert math.isnan(mean_ci([5.0])[1])


def test_iterations_to_threshold():
    import pandas as pd

    run = pd.DataFrame({"iteration": range(4), "success_rate": [0.0, 0.4, 0.5, 0.9]})
    assert iterations_to(run, "success_rate", 0.5) == 3
    assert iterations_to(run, "success_rate", 0.95) is None
    assert iterations_to(run, "success_rate", 0.5, after=2) == 1  # counted from iteration 2
    assert iterations_to(run, "success_rate", 0.1, after=1) == 1


def test_switch_table_counts_from_the_change(tmp_path):
    write_metrics_run(tmp_path, "sw", "m", 0, [0.0] * 6, [1.0, 1.0, 0.0, 0.2, 0.6, 1.0])
    write_metrics_run(tmp_path, "sw", "m", 1, [0.0] * 6, [1.0, 1.0, 0.0, 0.0, 0.0, 0.7])
    table = learning_curves.switch_table(load_runs(tmp_path), switch=2)
    m = [c.strip() for c in table.strip().splitlines()[2].strip("|").split("|")]
    assert m[2] == "1 ± 0" and m[3] == "0 ± 0"  # just before: every sample succeeded; at the switch none
    # 50% again after 3 (seed 0: iteration 4) and 4 (seed 1: iteration 5) iterations; 100% only seed 0
    assert m[4] == f"{_mean_half([3, 4])} (2/2 seeds)" and m[5] == "4 (1/2 seeds)"


def _mean_half(values):
    return learning_curves.fmt_mean_ci(*mean_ci(values))


def test_task_table_numbers(tmp_path):
    df = _fixture(tmp_path)
    table = learning_curves.task_table(df[df.task == "toy"], "mean_traj_reward", at=(2,), threshold=0.5)
    lines = table.strip().splitlines()
    assert lines[0] == (
        "| method | seeds | mean_traj_reward @ it 2 | mean_traj_reward @ it 3 | final success_rate | "
        "iterations to success_rate >= 0.5 |"
    )
    a = [c.strip() for c in lines[2].strip("|").split("|")]
    half2 = T_975_DF2 / math.sqrt(3)  # rewards 1, 2, 3 (and 4, 5, 6): std 1
    assert a[0] == "a" and a[1] == "3"
    assert a[2] == f"2 ± {half2:.2g}"
    assert a[3] == f"5 ± {half2:.2g}"
    half_s = T_975_DF2 * 0.4 / math.sqrt(3)  # success 0.2, 0.6, 1.0: mean 0.6, std 0.4
    assert a[4] == f"0.6 ± {half_s:.2g}"
    # seed 0 never reaches 0.5; seeds 1 and 2 at iterations 2 and 1: mean 1.5 over 2 seeds
    half_i = T_975_DF1 * math.sqrt(0.5) / math.sqrt(2)
    assert a[5] == f"1.5 ± {half_i:.2g} (2/3 seeds)"
    b = [c.strip() for c in lines[3].strip("|").split("|")]
    assert b[:3] == ["b", "1", "-1"] and b[5] == "never (0/1)"


def test_main_writes_tables_and_plots(tmp_path):
    _fixture(tmp_path / "runs")
    assert tabulate.main(["--root", str(tmp_path / "runs"), "--out", str(tmp_path / "out"), "--at", "2"]) == 0
    assert (tmp_path / "out" / "toy.md").read_text().count("| a |") == 1
    assert (tmp_path / "out" / "toy.png").stat().st_size > 1000
    assert tabulate.main(["--root", str(tmp_path / "empty"), "--out", str(tmp_path / "o2")]) == 2


def test_bad_threshold_and_unwritable_out_are_one_line(tmp_path, capsys):
    import os

    _fixture(tmp_path / "runs")
    root = ["--root", str(tmp_path / "runs"), "--at", "2"]
    for value in ("0", "1.5", "-0.2", "nan"):
        assert tabulate.main(root + ["--out", str(tmp_path / "o"), "--threshold", value]) == 2
        err = capsys.readouterr().err.strip()
        assert err == f"error: argument --threshold: {value} must be a rate in (0, 1]"
    a_file = tmp_path / "file"
    a_file.write_text("x")
    assert tabulate.main(root + ["--out", str(a_file)]) == 6
    assert capsys.readouterr().err.strip().startswith(f"error: cannot write into --out={a_file}: ")
    if os.geteuid() != 0:  # root writes into read-only folders
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        try:
            assert tabulate.main(root + ["--out", str(ro)]) == 6
            assert capsys.readouterr().err.strip().startswith(f"error: cannot write into --out={ro}: Permission denied")
        finally:
            ro.chmod(0o700)
    assert a_file.read_text() == "x"


def test_compare_k_ranks_the_methods_of_both_roots(tmp_path):
    from mjx_mips.analysis.k_comparison import ties_with_best
    from mjx_mips.commands import compare_k

    _fixture(tmp_path / "small")  # after 3 iterations a (5 ± ...) beats b (-1)
    write_metrics_run(tmp_path / "big", "toy", "a", 0, [0.0, -3.0], [0.0, 0.0])
    write_metrics_run(tmp_path / "big", "toy", "b", 0, [0.0, -2.0], [0.0, 0.0])
    write_metrics_run(tmp_path / "big", "toy", "c", 0, [0.0, 9.0], [0.0, 0.0])  # only in one root: not ranked
    out = tmp_path / "k.md"
    assert compare_k.main(["--roots", str(tmp_path / "small"), str(tmp_path / "big"), "--names", "S", "L",
                           "--at", "1", "--out", str(out)]) == 0
    text = out.read_text()
    assert "| method | S @ it 1 | S @ it 3 | L @ it 1 | L @ it 2 |" in text
    half = T_975_DF2 / math.sqrt(3)
    assert f"| a | 0 ± 0 (1) | 5 ± {half:.2g} (1) | 0 (1) | -3 (2) |" in text  # ties keep label order
    assert "| b | -1 (2) | -1 (2) | 0 (2) | -2 (1) |" in text
    assert "| c |" not in text
    assert "S @ it 1: a; S @ it 3: a; L @ it 1: a (b); L @ it 2: b." in text  # equal means are tied
    assert ties_with_best({"x": (1.0, 0.5, 3), "y": (0.6, 0.2, 3), "z": (0.2, 0.2, 3)}) == ("x", ["y"])
    assert compare_k.main(["--roots", str(tmp_path / "small"), str(tmp_path / "none")]) == 2
