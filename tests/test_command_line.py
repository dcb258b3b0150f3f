"""The edges of the command line (issue 23, third pass): every bad sweep, Hydra override, path or
value is exit status 2 and one line naming it, before anything is built or written; a read-only
out= is exit status 6 and its finished runs are still skipped; a multirun's record never lands in
the working directory.

The command line runs in this process (`cli.main`) with the search of tests/_fake_search.py,
whose calls tell whether anything would have compiled.
"""
import pathlib
import subprocess
import sys

import pytest

from _cli import ENV, unprivileged
from _fake_search import cli_run

HERE = pathlib.Path(__file__).resolve().parent
ARGS = ["task=synthetic", "batch=8", "iterations=2", "checkpoint_every=1", "progress=false"]



def refused(capsys, fake, out: pathlib.Path, *args, status=2) -> str:
    """The command is refused: one line, nothing built, nothing written under out. -> the line."""
    before = sorted(out.rglob("*")) if out.exists() else None
    code, lines = cli_run(capsys, *args)
    assert code == status and len(lines) == 1 and lines[0].startswith("error: "), (code, lines)
    assert fake == [], "something was built (compiled) before the refusal"
    assert (sorted(out.rglob("*")) if out.exists() else None) == before, "something was written"
    return lines[0]


# --------------------------------------------------------------------------- item 6: multirun edges


@pytest.mark.parametrize("args, needle", [
    (["-m", "nosuch=1,2"], "nosuch='1,2': unknown key"),
    (["-m", "method.nosuch=1,2"], "method.nosuch='1,2': unknown key for method mi_em"),
    (["-m", "+key=1,2"], "+key='1,2': settings can be set, not added (+) or deleted (~)"),
    (["-m", "~seed"], "settings can be set, not added (+) or deleted (~)"),
    (["-m", "method=glob(*)"], "glob sweeps are not supported"),
    (["-m", "seed=interval(0,1)"], "an interval sweep is not a list of runs"),
    (["-m", "seed=range(0,-3)"], "seed='range(0,-3)': the sweep is empty"),
    (["seed=0,1"], "seed='0,1': several values are a sweep: add -m"),
    (["-m", "hydra.sweeper.params.seed=0,1"], "hydra.sweeper.params.seed='0,1': of Hydra's settings only hydra/launcher="),
    (["-m", "hydra.sweeper.params={seed:'0,1'}"], "of Hydra's settings only hydra/launcher="),
    (["-m", "hydra/sweeper=basic"], "of Hydra's settings only hydra/launcher="),
    (["-m", "hydra.job.chdir=true"], "of Hydra's settings only hydra/launcher="),
    (["-m", "hydra.launcher.n_jobs=1,2"], "Hydra's settings take one value, not a sweep"),
    (["-m", "hydra/launcher=nosuch", "seed=0,1"], "Could not find 'hydra/launcher/nosuch'"),
    (["-m", "hydra/launcher=joblib", "hydra.launcher.nosuch=3"], "Could not override 'hydra.launcher.nosuch'"),
    (["--config-name", "nosuch"], "flag='--config-name': this command has one built-in configuration"),
    (["-cn", "nosuch"], "flag='-cn': this command has one built-in configuration"),
    (["--config-path=/tmp"], "this command has one built-in configuration"),
    (["--config-dir", "/tmp"], "this command has one built-in configuration"),
    (["--nosuch"], "flag='--nosuch': unknown flag"),
    (["-m", "label=" + "a" * 300], "must be a folder name of at most 255 bytes (it has 300)"),
])
def test_multirun_edges_are_one_line_before_anything_runs(tmp_path, capsys, fake, args, needle):
    out = tmp_path / "out"
    line = refused(capsys, fake, out, *ARGS, *args, f"out={out}")
    assert needle in line, line


# --------------------------------------------------------------------------- item 7: paths and names


def _run_folder(capsys, out: pathlib.Path) -> pathlib.Path:
    assert cli_run(capsys, *ARGS, f"out={out}")[0] == 0
    return out / "synthetic" / "mi_em" / "seed0"


def test_an_out_in_a_run_folder_is_refused_links_too(tmp_path, capsys, fake):
    run = _run_folder(capsys, tmp_path / "a")
    link = tmp_path / "link"
    link.symlink_to(run)
    fake.clear()
    for out in (run, run / "inner", link, link / "inner"):
        line = refused(capsys, fake, tmp_path / "a", *ARGS, f"out={out}")
        assert f"{run} " in line and "is a run's folder: out= must be a results root, not a run or inside one" in line, line
    staging = run.with_name("seed0.partial")  # a fresh run's staging folder is a run folder too
    staging.mkdir()
    (staging / "metrics.jsonl").write_text("")
    assert "is a run's folder" in refused(capsys, fake, tmp_path / "a", *ARGS, f"out={staging / 'x'}")
    staging.joinpath("metrics.jsonl").unlink()
    staging.rmdir()
    # a results root, or a folder beside the runs, is fine
    assert cli_run(capsys, *ARGS, "seed=1", f"out={tmp_path / 'a'}")[0] == 0


@pytest.mark.parametrize("value, needle", [
    ("label='a\nb'", "must be a folder name without control characters"),
    ("label='a\tb'", "without control characters"),
    ("label='" + "é" * 128 + "'", "must be a folder name of at most 255 bytes (it has 256)"),
    ("label='  x'", "must be a folder name without spaces at its start or end"),
    ("label=.hidden", "must be a plain folder name"),
    ("out='  /abs'", "out='  /abs': must be a path without spaces at its start or end"),
    ("out='/abs  '", "must be a path without spaces at its start or end"),
    ("out='/tmp/a\nb'", "must be a path without control characters"),
])
def test_names_that_no_folder_should_have_are_refused(tmp_path, capsys, fake, value, needle):
    args = [value] if value.startswith("out=") else [value, f"out={tmp_path}"]
    line = refused(capsys, fake, tmp_path, *ARGS, *args)
    assert needle in line, line


def test_paths_longer_than_the_file_system_allows_are_refused(tmp_path, capsys, fake):
    long_name = tmp_path / ("x" * 256)
    assert "has 256 bytes; this file system allows 255" in refused(capsys, fake, tmp_path, *ARGS, f"out={long_name}")
    deep = tmp_path.joinpath(*["d" * 200] * 21)  # > 4096 bytes in all
    assert "this file system allows 4095" in refused(capsys, fake, tmp_path, *ARGS, f"out={deep}")


# --------------------------------------------------------------------------- item 10: edge values and paths


@pytest.mark.parametrize("args, needle", [
    (["method.epsilon=1e39"], "method.epsilon=1e+39: must be a number of float32's range (|value| <= 3.402823e+38)"),
    (["method.epsilon=-1e39"], "float32's range"),
    (["method.min_obs_std=1e-39"], "must be >= 1.175494e-38 (float32's smallest normal number"),
    (["method=pi2", "method.h=1e39"], "method.h=1e+39: must be a number of float32's range"),
    (["method=cmaes", "method.std_init=3.5e38"], "float32's range"),
    (["method=pi2", "method.min_std=1e300"], "float32's range"),
])
def test_settings_beyond_float32_are_refused(tmp_path, capsys, fake, args, needle):
    assert needle in refused(capsys, fake, tmp_path, *ARGS, *args, f"out={tmp_path}")


@pytest.mark.parametrize("args, needle", [
    (["-m", "hydra/launcher=submitit_local", "hydra.launcher.timeout_min=-1"], "hydra.launcher.timeout_min=-1: must be an integer >= 1"),
    (["-m", "hydra/launcher=submitit_local", "hydra.launcher.cpus_per_task=0"], "hydra.launcher.cpus_per_task=0: must be an integer >= 1"),
    (["-m", "hydra/launcher=joblib", "hydra.launcher.n_jobs=0"], "hydra.launcher.n_jobs=0: must be a number of parallel jobs >= 1, or -1"),
    (["physics=warp"], "physics='warp': task synthetic has no physics model to simulate: physics=warp needs one"),
    (["method=mi_em_cond", "method.memory=test", "method.alpha=1e-39"], "method.alpha=1e-39: must be >= 1.175494e-38"),
    (["method=mi_em_mix", "method.e_const=1e-39"], "method.e_const=1e-39: must be 0 or at least 1.175494e-38 in size"),
])
def test_values_their_consumer_cannot_mean_are_refused(tmp_path, capsys, fake, args, needle):
    """Issue 46: accepted, then a job killed for its time limit (Submitit's timeout_min=-1, which it
    tells to rerun), a launcher of no worker, a physics for a task it cannot simulate, a rate or a
    fraction below float32's smallest normal number, which the device reads as 0."""
    assert needle in refused(capsys, fake, tmp_path, *ARGS, *args, f"out={tmp_path}")


def test_float32_edges_that_are_allowed():
    from mjx_mips.validation import FLOAT32_MAX, FLOAT32_TINY, number

    import numpy as np

    check = number(positive=True)
    assert check("x", FLOAT32_MAX) == FLOAT32_MAX and np.isfinite(np.float32(FLOAT32_MAX))
    assert check("x", FLOAT32_TINY) == FLOAT32_TINY and np.float32(FLOAT32_TINY) > 0
    assert number(non_negative=True)("x", 0) == 0.0


def test_dangling_and_looping_links_and_files_as_out_are_refused(tmp_path, capsys, fake):
    dangling, loop, f = tmp_path / "dangling", tmp_path / "loop", tmp_path / "file"
    dangling.symlink_to(tmp_path / "nowhere")
    loop.symlink_to(loop)
    f.write_text("")
    assert f"{dangling} is a symbolic link to {tmp_path / 'nowhere'}, which does not exist" in refused(
        capsys, fake, tmp_path, *ARGS, f"out={dangling}")
    assert f"{dangling} is a symbolic link" in refused(capsys, fake, tmp_path, *ARGS, f"out={dangling / 'sub'}")
    assert f"{loop} is a symbolic link that loops" in refused(capsys, fake, tmp_path, *ARGS, f"out={loop}")
    assert f"{f} is a file, not a folder" in refused(capsys, fake, tmp_path, *ARGS, f"out={f / 'sub'}")


def test_a_multirun_over_out_writes_its_record_into_an_out_not_the_working_directory(tmp_path, capsys, fake, monkeypatch):
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    status, lines = cli_run(capsys, "-m", *ARGS, f"out={tmp_path / 'A'},{tmp_path / 'B'}")
    assert status == 0, lines
    assert list(cwd.iterdir()) == []
    assert (tmp_path / "A" / "multirun.yaml").exists() and not (tmp_path / "B" / "multirun.yaml").exists()
    for root in "AB":
        assert (tmp_path / root / "synthetic" / "mi_em" / "seed0" / "summary.json").exists()


def test_the_callers_logging_is_left_alone(tmp_path, capsys, fake):
    """cli.main in a process that already logs (JAX's absl handler, a user's handler) neither
    closes those handlers' streams nor disables existing loggers: Hydra's "disabled" logging did
    both, and closed the stream pytest captures into."""
    import io
    import logging

    stream = io.StringIO()
    handler = logging.StreamHandler(stream)
    root, jax_log = logging.getLogger(), logging.getLogger("jax")
    root.addHandler(handler)
    try:
        assert cli_run(capsys, *ARGS, f"out={tmp_path}")[0] == 0
        assert cli_run(capsys, "-m", *ARGS, "seed=0,1", f"out={tmp_path}")[0] == 0
        assert handler in root.handlers and not stream.closed and not jax_log.disabled
        logging.getLogger("mine").warning("still heard")
        assert "still heard" in stream.getvalue()
    finally:
        root.removeHandler(handler)


# --------------------------------------------------------------------------- item 10: a read-only out=


def test_a_read_only_out_is_exit_6_and_its_finished_runs_are_still_skipped(tmp_path, capsys, fake):
    out = tmp_path / "ro"
    assert cli_run(capsys, *ARGS, f"out={out}")[0] == 0
    prefix = unprivileged()
    for p in [out, *out.rglob("*")]:
        p.chmod(p.stat().st_mode & ~0o222)
    try:
        before = {str(p): p.stat().st_mtime_ns for p in [out, *out.rglob("*")]}

        def run(*args):
            r = subprocess.run([*prefix, sys.executable, str(HERE / "_fake_cli.py"), "--", *ARGS, *args, f"out={out}"],
                               capture_output=True, text=True, env=ENV, cwd=tmp_path, timeout=600)
            return r.returncode, r.stderr.strip().splitlines()[-3:]

        status, lines = run()
        assert status == 0 and len(lines) == 1 and "finished already" in lines[0], (status, lines)
        status, lines = run("-m", "seed=0")  # a multirun too: its record goes elsewhere
        assert status == 0 and len(lines) == 1 and "finished already" in lines[0], (status, lines)
        status, lines = run("seed=1")
        assert status == 6 and len(lines) == 1, (status, lines)
        assert lines[0].startswith(f"error: [synthetic/mi_em/seed1] cannot write {out / 'synthetic' / 'mi_em'} (read-only"), lines
        assert {str(p): p.stat().st_mtime_ns for p in [out, *out.rglob("*")]} == before
    finally:
        for p in [out, *out.rglob("*")]:
            p.chmod(p.stat().st_mode | 0o200)
