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


# ---- damaged or inconsistent folders: one line each, never a traceback -------------------------
import math
import shutil
import warnings

import yaml

from mjx_mips.experiment.results import load_runs
from mjx_mips.experiment.store import Damaged, check_summary_final


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """A real finished 3-iteration run (synthetic, K = 16), made once; tests damage copies of it."""
    from mjx_mips.experiment import cli

    out = tmp_path_factory.mktemp("tiny")
    assert cli.main(["task=synthetic", "batch=16", "iterations=3", "progress=false", f"out={out}"]) == 0
    return out / "synthetic" / "mi_em" / "seed0"


def _copy(tiny_run, tmp_path) -> pathlib.Path:
    folder = tmp_path / "synthetic" / "mi_em" / "seed0"
    shutil.copytree(tiny_run, folder)
    return folder


def _edit_config(folder, **values):
    config = yaml.safe_load((folder / "config.yaml").read_text())
    (folder / "config.yaml").write_text(yaml.safe_dump(config | values, sort_keys=False))


def _skipped(root, folder) -> str:
    """load_runs(root) loads nothing and warns once, naming folder: -> the warning; strict raises."""
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        df = load_runs(root)
    assert df.empty, df
    (msg,) = [str(x.message) for x in w]
    assert msg.startswith(f"load_runs: skipped {folder}: ") and "\n" not in msg
    with pytest.raises(Damaged, match="is not a loadable run"):
        load_runs(root, strict=True)
    return msg


def _damaged(folder, match) -> str:
    with pytest.raises(Damaged, match=match) as e:
        load_run(folder)
    assert "\n" not in str(e.value)
    return str(e.value)


@pytest.mark.parametrize("seed", ["abc", [0]])
def test_a_seed_that_is_not_an_integer_is_damaged_not_a_traceback(tiny_run, tmp_path, seed):
    """Was a raw ValueError / TypeError of int() in load_run; run.py exits 5 for the same folder."""
    folder = _copy(tiny_run, tmp_path)
    _edit_config(folder, seed=seed)
    _damaged(folder, r"config.yaml holds a setting this version does not accept: seed=")
    assert "seed=" in _skipped(tmp_path, folder)


@pytest.mark.parametrize("setting", [{"chunk": "abc"}, {"n_seeds": "x"}, {"log": "bogus"}])
def test_load_runs_refuses_a_wrong_typed_setting_as_load_run_does(tiny_run, tmp_path, setting):
    """Settings outside the checked identity were tabulated as data by load_runs while load_run
    refused the folder: both now check config.yaml the same way (store.check_settings)."""
    folder = _copy(tiny_run, tmp_path)
    assert len(load_runs(tmp_path)) == 3
    _edit_config(folder, **setting)
    (key,) = setting
    _damaged(folder, f"does not accept: {key}=")
    assert f"does not accept: {key}=" in _skipped(tmp_path, folder)


@pytest.mark.parametrize("setting", [{"log": [1]}, {"shard": ["x"]}])
def test_a_list_valued_setting_is_skipped_not_a_pandas_error(tiny_run, tmp_path, setting):
    """Was pandas' "Length of values (1) does not match length of index (3)" from load_runs."""
    folder = _copy(tiny_run, tmp_path)
    _edit_config(folder, **setting)
    (key,) = setting
    assert f"does not accept: {key}=" in _skipped(tmp_path, folder)


def test_an_unknown_methods_list_setting_is_one_value_per_row(tmp_path):
    """A method this version does not register has settings nobody can check: a list among them
    is a column holding the list in each row (pandas spread it, or failed on another length)."""
    folder = tmp_path / "toy" / "a" / "seed0"
    folder.mkdir(parents=True)
    (folder / "metrics.jsonl").write_text("".join(json.dumps({"iteration": i, "r": float(i)}) + "\n" for i in range(3)))
    (folder / "config.yaml").write_text(yaml.safe_dump({"task": "toy", "seed": 0, "method": {"name": "a", "knots": [1, 2]}}))
    df = load_runs(tmp_path)
    assert len(df) == 3 and list(df["method.knots"]) == [[1, 2]] * 3 and list(df.r) == [0.0, 1.0, 2.0]


@pytest.mark.parametrize("value", [123, float("nan")])
def test_a_summary_whose_final_value_is_not_the_last_rows_is_damaged(tiny_run, tmp_path, value):
    """summary.json's final values are copies of the last metrics row's (the digests cover the
    rows only): one edited, or NaN where the row is finite, was read as the run's result."""
    folder = _copy(tiny_run, tmp_path)
    summary = json.loads((folder / "summary.json").read_text())
    assert math.isfinite(summary["final"]["mean_traj_reward"])
    summary["final"]["mean_traj_reward"] = value
    (folder / "summary.json").write_text(json.dumps(summary, indent=1))
    _damaged(folder, r"summary.json is damaged \(its final mean_traj_reward=")
    assert "final mean_traj_reward=" in _skipped(tmp_path, folder)


def test_summary_final_values_compare_exactly_nan_equal_to_nan():
    path = pathlib.Path("summary.json")
    check_summary_final({"final": {"x": float("nan"), "n": 3}}, [{"x": 0.0}, {"x": float("nan"), "n": 3}], path)
    with pytest.raises(Damaged, match="final y=1 is no value of the last metrics row"):
        check_summary_final({"final": {"y": 1}}, [{"x": 0.0}], path)


def test_a_row_past_the_configured_iterations_is_damaged(tiny_run, tmp_path):
    """A finished run's summary deleted and a made-up row of iteration 3 appended to its 3
    iterations: load_runs returned 4 rows without a word."""
    folder = _copy(tiny_run, tmp_path)
    (folder / "summary.json").unlink()
    rows = [json.loads(line) for line in (folder / "metrics.jsonl").read_text().splitlines()]
    assert len(load_runs(tmp_path)) == 3  # killed after its last checkpoint: loads
    made_up = rows[-1] | {"iteration": 3, "rollouts": 64}
    with open(folder / "metrics.jsonl", "a") as f:
        f.write(json.dumps(made_up) + "\n")
    _damaged(folder, "metrics.jsonl holds a row of iteration 3, past the 3 iterations of its configuration")
    assert "past the 3 iterations" in _skipped(tmp_path, folder)
    # a duplicate or out-of-order iteration: parse_metrics' check, one line too
    (folder / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in [rows[0], rows[0], rows[2]]))
    assert "line 2 is not the row of iteration 1" in _skipped(tmp_path, folder)


@pytest.mark.parametrize("name", ["metrics.jsonl", "summary.json", "checkpoint.npz"])
@pytest.mark.parametrize("kind", ["pipe", "device"])
def test_a_run_file_that_is_not_a_regular_file_is_damaged_at_once(tiny_run, tmp_path, name, kind):
    """A run's file replaced by a named pipe (its read blocked until some process wrote to it) or
    a link to a device (/dev/null read as empty; /dev/zero until memory ran out): one line, read
    never begun, load_run and load_runs alike (store.read_regular). A thread writes into the pipe
    after 5 s, so that a reader that blocked on it fails this test instead of hanging it."""
    import os
    import threading
    import time

    folder = _copy(tiny_run, tmp_path)
    (folder / name).unlink()
    if kind == "pipe":
        os.mkfifo(folder / name)

        def unblock():
            time.sleep(5)
            with open(folder / name, "wb") as f:  # blocks until a reader opens it: only one that blocked
                f.write(b"late bytes")

        threading.Thread(target=unblock, daemon=True).start()
    else:
        (folder / name).symlink_to("/dev/null")
    t0 = time.monotonic()
    _damaged(folder, f"{name} is damaged \\(OSError: not a regular file \\(a pipe, device or socket is never read\\)\\)")
    assert "not a regular file" in _skipped(tmp_path, folder)
    assert time.monotonic() - t0 < 5


def test_a_run_file_larger_than_any_run_writes_is_damaged_unread(tiny_run, tmp_path):
    """A metrics.jsonl of more than store.MAX_FILE_BYTES (a sparse file: nothing on disk) is refused
    from its size, before a byte of it is read into memory."""
    from mjx_mips.experiment.store import MAX_FILE_BYTES

    folder = _copy(tiny_run, tmp_path)
    with open(folder / "metrics.jsonl", "r+b") as f:
        f.truncate(MAX_FILE_BYTES + 1)
    _damaged(folder, f"metrics.jsonl is damaged \\(OSError: larger than {MAX_FILE_BYTES} bytes")


def test_finished_only_leaves_out_runs_whose_config_says_no_iterations(tmp_path):
    """A hand-written config.yaml without `iterations` (load_runs reads it: nothing to check its
    rows against) tells no end: its run is not counted as finished (finished_only was an
    AttributeError of pandas, a traceback out of mi_answer and switch_timing)."""
    from mjx_mips.experiment.results import finished_only

    folder = tmp_path / "toy" / "a" / "seed0"
    folder.mkdir(parents=True)
    (folder / "metrics.jsonl").write_text("".join(json.dumps({"iteration": i, "r": float(i)}) + "\n" for i in range(3)))
    (folder / "config.yaml").write_text(yaml.safe_dump({"task": "toy", "seed": 0, "method": {"name": "a"}}))
    df = load_runs(tmp_path)
    assert len(df) == 3 and finished_only(df).empty


def test_a_summary_edited_anywhere_is_damaged_its_final_distribution_too(tiny_run, tmp_path, capsys):
    """summary.json carries a digest of all it holds and of the checkpoint it was written after:
    its final distribution's evaluation (which no metrics row holds, so check_summary_final could
    not see it) edited by hand loaded without a word, strict or not; now load_run, load_runs and
    the runner's skip of a finished run (status 5) refuse it in one line. A summary without a
    digest (older runs, results/) still loads."""
    from mjx_mips.experiment import cli
    from mjx_mips.experiment.store import summary_digest

    folder = _copy(tiny_run, tmp_path)
    good = json.loads((folder / "summary.json").read_text())
    assert good["digest"] == summary_digest(good) and good["checkpoint_digest"]
    edited = good | {"final_distribution": good["final_distribution"] | {"mean_traj_reward": 0.5}}
    (folder / "summary.json").write_text(json.dumps(edited, indent=1))
    _damaged(folder, r"summary.json is damaged \(its digest does not match its contents: edited\?\)")
    assert "its digest does not match its contents" in _skipped(tmp_path, folder)
    assert cli.main(["task=synthetic", "batch=16", "iterations=3", "progress=false", f"out={tmp_path}"]) == 5
    assert "summary.json is damaged (its digest does not match its contents: edited?)" in capsys.readouterr().err
    # re-digested by hand, but after another checkpoint than the one there
    other = good | {"checkpoint_digest": "0" * 64}
    (folder / "summary.json").write_text(json.dumps(other | {"digest": summary_digest(other)}, indent=1))
    _damaged(folder, r"summary.json was written after another checkpoint than checkpoint.npz")
    # a summary written before summaries had digests
    old = {k: v for k, v in good.items() if k not in ("digest", "checkpoint_digest")}
    (folder / "summary.json").write_text(json.dumps(old, indent=1))
    assert load_run(folder).summary == old and len(load_runs(tmp_path, strict=True)) == 3
