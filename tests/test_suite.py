"""The test suite itself (issue 23, item 2): no test reads or writes a user's results. Every
command line a test runs names an out= in its tmp folder (tests/_cli.py refuses one without), and
conftest.py fails the session if the default results folders (runs/, outputs/, multirun/ of the
repository and of the working directory) changed while it ran; here, that its check sees a change."""
import pytest

from _cli import run_cli, start_cli
from conftest import _snapshot


def test_a_command_line_without_out_is_refused_before_it_runs():
    for start in (run_cli, start_cli):
        with pytest.raises(ValueError, match="give the command line an out= in the test's tmp folder"):
            start("task=synthetic", "iterations=1")


def test_the_session_check_sees_every_change_to_a_results_folder(tmp_path):
    root = tmp_path / "runs"
    assert _snapshot(root) is None
    (root / "viapoint" / "mi_em" / "seed0").mkdir(parents=True)
    (root / "viapoint" / "mi_em" / "seed0" / "metrics.jsonl").write_text("{}\n")
    before = _snapshot(root)
    assert before == _snapshot(root)
    (root / "viapoint" / "mi_em" / "seed0" / "metrics.jsonl").write_text('{"iteration": 0}\n')  # changed
    assert _snapshot(root) != before
    before = _snapshot(root)
    (root / "viapoint" / "mi_em" / "seed1").mkdir()  # added
    assert _snapshot(root) != before
