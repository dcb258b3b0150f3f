"""sweeps/mi_answer.py: each K judged against the reference at that K, a run given twice or a
root without the tasks it judges refused, the tasks and switches it is given counted, what each
fixed task separates said, and its outputs whole under a kill at each write.
"""
from __future__ import annotations


import pytest

from _builders import answer_roots
from _cli import check_kill_at_writes, script


def test_mi_answer_judges_each_k_alone_and_refuses_a_run_twice_or_roots_without_its_tasks(tmp_path, capsys):
    """The same labels and seeds at two K are two studies (one answer each, against the reference
    at that K), not a run twice; a root given twice is refused, and so are roots holding no run
    of a switching task or of a fixed task (once an empty answer with status 0)."""
    from mjx_mips.commands import mi_answer

    small, large = answer_roots(tmp_path / "k8", 9, batch=8), answer_roots(tmp_path / "k16", 12, batch=16)
    out = tmp_path / "answer"
    argv = ["--switch-root", str(small["switch"]), str(large["switch"]), "--fixed-root", str(small["fixed"]), str(large["fixed"])]
    assert mi_answer.main([*argv, "--out", str(out)]) == 0
    text = (out.with_suffix(".md")).read_text()
    assert "**At K = 8.**" in text and "**At K = 16.**" in text and "| 16 | m |" in text and "| 8 | m |" in text
    capsys.readouterr()
    twice = ["--switch-root", str(small["switch"]), str(small["switch"]), "--fixed-root", str(small["fixed"])]
    assert mi_answer.main([*twice, "--out", str(tmp_path / "no")]) == 2
    assert "viapoint_switch100/m/seed0 at K = 8 is in two of the roots" in capsys.readouterr().err
    swapped = ["--switch-root", str(small["fixed"]), "--fixed-root", str(small["switch"])]
    assert mi_answer.main([*swapped, "--out", str(tmp_path / "no")]) == 2
    assert "--switch-root: no finished run of a task with a switch" in capsys.readouterr().err
    assert not list(tmp_path.glob("no*"))


def test_mi_answer_counts_the_tasks_and_switches_it_is_given_and_says_what_separates(tmp_path, capsys):
    """--fixed-tasks and --switches choose what the target counts (the Panda study: one switch, its
    own fixed tasks); --separation tabulates, per fixed task, the labels whose 95% intervals do not
    overlap the reference's ("m" succeeds after 12 iterations in both seeds, reward_em after 5);
    an unknown task or a switch of 0 is one line and status 2."""
    from mjx_mips.commands import mi_answer

    roots, out = answer_roots(tmp_path / "runs", 12), tmp_path / "answer"
    argv = ["--switch-root", str(roots["switch"]), "--fixed-root", str(roots["fixed"])]
    assert mi_answer.main([*argv, "--fixed-tasks", "reach7", "--switches", "100", "--separation", "--out", str(out)]) == 0
    text = out.with_suffix(".md").read_text()
    assert "at S = 100, and on each fixed task" in text and "S = 200" not in text
    assert "viapoint:" not in text and "reach7: samples' success" in text
    row = next(line for line in text.splitlines() if line.startswith("| reach7 (the reference: 5"))
    assert "| m (iterations: 12" in row and row.endswith("| none |")
    for bad, says in (("--fixed-tasks=nosuch", "--fixed-tasks='nosuch': comma-separated task names"),
                      ("--switches=0", "--switches='0': comma-separated positive iterations")):
        capsys.readouterr()
        assert mi_answer.main([*argv, bad, "--out", str(tmp_path / "no")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and says in err[0], err
    assert not list(tmp_path.glob("no*"))


@pytest.mark.slow
def test_mi_answer_killed_at_each_write(tmp_path):
    """mi_answer.py: <out>.md, then <out>.png. Fast twin: test_choose_knob_killed_at_its_write_leaves_the_old_table."""
    roots = {"old": answer_roots(tmp_path / "old_runs", 9), "new": answer_roots(tmp_path / "new_runs", 12)}
    check_kill_at_writes(tmp_path, lambda out, v: [script("mi_answer"), "--switch-root", roots[v]["switch"], "--fixed-root",
                                                   roots[v]["fixed"], "--header", v, "--out", out / "mi_answer"], [1, 2])
