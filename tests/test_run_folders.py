"""Run folders (issue 23, third pass): what the runner leaves on disk is checked whole, a damaged
folder is reported and kept, the loader survives every folder the runner makes, and a kill at any
step of overwrite=true's swap is repaired.

The command line runs in this process (`cli.main`, exit status and stderr as a user sees them)
with the search of tests/_fake_search.py: the run folders do not depend on what the phases
compute, and nothing compiles. Process faults (kills) run in real processes (tests/_fake_cli.py).
"""
import json
import pathlib
import signal
import subprocess
import sys
import warnings

import numpy as np
import pytest
import yaml

from _cli import ENV
from _fake_search import cli_run, patch
from mjx_mips.experiment import cli
from mjx_mips.experiment.results import load_runs
from mjx_mips.experiment.store import Damaged

HERE = pathlib.Path(__file__).resolve().parent
ARGS = ["task=synthetic", "batch=8", "iterations=4", "checkpoint_every=2", "progress=false"]



def one_line(result, status: int, needle: str) -> None:
    code, lines = result
    assert code == status and len(lines) == 1 and needle in lines[0], (code, lines)


def files(root: pathlib.Path) -> dict:
    """Every file under root (hidden ones too) and its bytes."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def rows(folder: pathlib.Path) -> list[dict]:
    return [json.loads(line) for line in (folder / "metrics.jsonl").read_text().splitlines()]


def finished_run(capsys, out: pathlib.Path, *extra) -> pathlib.Path:
    assert cli_run(capsys, *ARGS, *extra, f"out={out}")[0] == 0
    return out / "synthetic" / "mi_em" / "seed0"


def killed_run(capsys, monkeypatch, out: pathlib.Path) -> pathlib.Path:
    """A run stopped at iteration 3 (Ctrl-C): its checkpoint at 2, rows 0-2."""
    patch(monkeypatch, interrupt_at=3)
    status, lines = cli_run(capsys, *ARGS, f"out={out}")
    assert status == 130 and lines[-1] == "interrupted; rerun the same command to resume", lines
    patch(monkeypatch)
    return out / "synthetic" / "mi_em" / "seed0"


# --------------------------------------------------------------------------- item 1: a folder without its config


@pytest.mark.parametrize("how", ["finished", "killed"])
def test_a_folder_without_its_config_is_damaged_and_kept(tmp_path, capsys, monkeypatch, fake, how):
    folder = finished_run(capsys, tmp_path) if how == "finished" else killed_run(capsys, monkeypatch, tmp_path)
    (folder / "config.yaml").unlink()
    (folder / "notes.txt").write_text("the user's own file\n")
    before = files(tmp_path)
    fake.clear()
    one_line(cli_run(capsys, *ARGS, f"out={tmp_path}"), 5, "seed0 holds files but no config.yaml (nothing was deleted)")
    assert files(tmp_path) == before and fake == []  # nothing deleted, nothing built
    # overwrite=true is the user asking for it: the folder is redone
    assert cli_run(capsys, *ARGS, "overwrite=true", f"out={tmp_path}")[0] == 0
    assert not (folder / "notes.txt").exists() and [r["iteration"] for r in rows(folder)] == [0, 1, 2, 3]


def test_an_empty_run_folder_or_a_file_in_its_place(tmp_path, capsys, fake):
    folder = tmp_path / "synthetic" / "mi_em" / "seed0"
    folder.mkdir(parents=True)  # nothing to keep: a fresh run
    assert cli_run(capsys, *ARGS, f"out={tmp_path}")[0] == 0 and (folder / "summary.json").exists()
    other = tmp_path / "synthetic" / "mi_em" / "seed1"
    other.write_text("a file where a run folder goes")
    for extra in ([], ["overwrite=true"]):  # not even overwrite=true deletes a file that is no run
        one_line(cli_run(capsys, *ARGS, "seed=1", *extra, f"out={tmp_path}"), 2, "seed1 is a file")
    assert other.read_text() == "a file where a run folder goes"


# --------------------------------------------------------------------------- item 3: the loader


def test_load_runs_loads_the_good_runs_and_warns_once_per_other_folder(tmp_path, capsys, fake):
    good = finished_run(capsys, tmp_path)
    label = good.parent
    text = (good / "metrics.jsonl").read_text()
    damaged = {
        "seed1.partial": None,  # a killed fresh run
        "seed0.old": None,  # the run an overwrite replaces
        "seedX": None,  # not seed<number>
        "seed2": ("config.yaml", b"task: [unclosed"),
        "seed3": ("config.yaml", b"- a\n- list\n"),
        "seed4": ("config.yaml", b"a string\n"),
        "seed5": ("config.yaml", b"\xff\xfe binary"),
        "seed6": ("metrics.jsonl", b"[1, 2]\n"),
        "seed7": ("metrics.jsonl", b"\xff\n"),
        "seed8": ("metrics.jsonl", None),  # a directory
        "seed9": ("metrics.jsonl", text[:-5].encode()),  # a finished run's last line torn
        "seed10": ("metrics.jsonl", (text + text.splitlines()[-1] + "\n").encode()),  # a row twice
        "seed11": ("metrics.jsonl", text.replace(text.splitlines()[1], "garbage").encode()),
        "seed12": ("metrics.jsonl", "".join(text.splitlines(True)[:3]).encode()),  # 3 rows of a finished 4-iteration run
        "seed13": ("config.yaml", None),  # config.yaml is a directory
    }
    import shutil

    for name, damage in damaged.items():
        shutil.copytree(good, label / name)
        if damage is not None:
            path = label / name / damage[0]
            path.unlink()
            path.mkdir() if damage[1] is None else path.write_bytes(damage[1])
    (label / "seed0.owner").write_text("{}")  # files beside the runs: not folders, not warned about
    (label / ".seed0.owner.tmp123").write_text("{}")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        df = load_runs(tmp_path)
    assert sorted(df.seed.unique()) == [0] and list(df.iteration) == [0, 1, 2, 3]
    messages = [str(w.message) for w in caught]
    assert len(messages) == len(damaged), messages
    for name in damaged:  # each folder once, by name, with the reason
        assert sum(f"skipped {label / name}:" in m for m in messages) == 1, (name, messages)
        assert all("\n" not in m for m in messages)
    with pytest.raises(Damaged) as e:
        load_runs(tmp_path, strict=True)
    assert str(e.value).startswith("load_runs(strict=True): ") and "\n" not in str(e.value)


# --------------------------------------------------------------------------- item 4: integrity


def test_a_row_of_another_run_is_refused_on_resume(tmp_path, capsys, monkeypatch, fake):
    mine = killed_run(capsys, monkeypatch, tmp_path / "a")
    other = finished_run(capsys, tmp_path / "b")  # the same configuration: another run id
    with open(mine / "metrics.jsonl", "a") as f:  # rows 0-2, then another run's row 3
        f.write(json.dumps(rows(other)[3]) + "\n")
    before = files(tmp_path / "a")
    one_line(cli_run(capsys, *ARGS, f"out={tmp_path / 'a'}"), 5, "metrics.jsonl line 4 belongs to another run")
    assert files(tmp_path / "a") == before


def _another_runs_row(n: int):
    """Row n replaced by the same row of another run (another run id)."""
    def damage(text: str) -> str:
        lines = text.splitlines()
        lines[n] = json.dumps(json.loads(lines[n]) | {"run_id": "0" * 32})
        return "\n".join(lines) + "\n"
    return damage


@pytest.mark.parametrize("damage, needle", [
    (lambda t: t[:-3], "metrics.jsonl line 4 is torn"),
    (lambda t: t + t.splitlines(True)[-1], "metrics.jsonl line 5 is not the row of iteration 4"),
    (lambda t: t.replace(t.splitlines()[2], "not json"), "metrics.jsonl line 3 is not the row of iteration 2"),
    (lambda t: "".join(t.splitlines(True)[:3]), "metrics.jsonl holds 3 rows for the 4 iterations of a finished run"),
    (_another_runs_row(3), "metrics.jsonl line 4 belongs to another run"),
    (lambda t: t.encode() + b"\xff\n", "metrics.jsonl is damaged (UnicodeDecodeError"),
])
def test_a_finished_run_is_checked_whole_before_it_is_skipped(tmp_path, capsys, fake, damage, needle):
    folder = finished_run(capsys, tmp_path)
    text = (folder / "metrics.jsonl").read_text()
    damaged = damage(text)
    (folder / "metrics.jsonl").write_bytes(damaged if isinstance(damaged, bytes) else damaged.encode())
    before = files(tmp_path)
    fake.clear()
    one_line(cli_run(capsys, *ARGS, f"out={tmp_path}"), 5, needle)
    assert files(tmp_path) == before and fake == []


def test_a_hand_edited_config_is_refused_whatever_the_command_says(tmp_path, capsys, fake):
    folder = finished_run(capsys, tmp_path)
    config = folder / "config.yaml"
    config.write_text(config.read_text().replace("epsilon: 0.5", "epsilon: 0.7"))
    before = files(tmp_path)
    for eps in ("0.7", "0.5"):
        one_line(cli_run(capsys, *ARGS, f"method.epsilon={eps}", f"out={tmp_path}"), 5,
                 "checkpoint.npz was written by another configuration (method.epsilon=0.5->0.7; config.yaml, written with it, says otherwise")
    assert files(tmp_path) == before


def _checkpoint(folder: pathlib.Path) -> dict:
    with np.load(folder / "checkpoint.npz") as z:
        return dict(z.items())


def _rewrite(folder: pathlib.Path, **changes) -> None:
    arrays = _checkpoint(folder) | changes
    with open(folder / "checkpoint.npz", "wb") as f:
        np.savez(f, **arrays)


@pytest.mark.parametrize("edit, needle", [
    ("iteration", "checkpoint.npz is damaged (its digest does not match its contents)"),  # digest kept, iteration edited
    ("fraction", "its iteration is not a non-negative integer"),
    ("array", "checkpoint.npz is damaged (its digest does not match its contents)"),
    ("other_run", "checkpoint.npz belongs to another run"),
    ("summary", "summary.json belongs to another run"),
])
def test_a_checkpoint_is_tied_to_its_iteration_state_and_run(tmp_path, capsys, monkeypatch, fake, edit, needle):
    folder = killed_run(capsys, monkeypatch, tmp_path / "a") if edit != "summary" else finished_run(capsys, tmp_path / "a")
    other = finished_run(capsys, tmp_path / "b")
    if edit == "iteration":
        _rewrite(folder, iteration=np.asarray(3))
    elif edit == "fraction":
        _rewrite(folder, iteration=np.asarray(2.5))
    elif edit == "array":
        ckpt = _checkpoint(folder)
        _rewrite(folder, **{"state.promp.mu_w": ckpt["state.promp.mu_w"] + 1})
    elif edit == "other_run":  # another run's checkpoint, of this folder's configuration
        (folder / "checkpoint.npz").write_bytes((other / "checkpoint.npz").read_bytes())
    else:
        (folder / "summary.json").write_bytes((other / "summary.json").read_bytes())
    before = files(tmp_path / "a")
    fake.clear()
    one_line(cli_run(capsys, *ARGS, f"out={tmp_path / 'a'}"), 5, needle)
    assert files(tmp_path / "a") == before and fake == []


# --------------------------------------------------------------------------- the loaders check as the runner does


def _edit_config(folder, old, new):
    config = folder / "config.yaml"
    assert old in config.read_text()
    config.write_text(config.read_text().replace(old, new))


def _edit_row_value(folder):
    lines = (folder / "metrics.jsonl").read_text().splitlines()
    row = json.loads(lines[1])
    lines[1] = json.dumps(row | {"mean_reward": row["mean_reward"] + 1.0})
    (folder / "metrics.jsonl").write_text("\n".join(lines) + "\n")


def _truncate_rows(folder, n):
    (folder / "metrics.jsonl").write_text("".join((folder / "metrics.jsonl").read_text().splitlines(True)[:n]))


@pytest.mark.parametrize("case, needle", [
    ("epsilon_edited", "checkpoint.npz was written by another configuration (method.epsilon=0.5->0.7"),
    ("batch_deleted", "checkpoint.npz was written by another configuration (batch=8->None"),
    ("summary_of_another_run", "summary.json belongs to another run"),
    ("checkpoint_of_another_seed", "checkpoint.npz was written by another configuration (seed=1->0"),
    ("rows_short_of_the_checkpoint", "metrics.jsonl covers iterations 0..0 but the checkpoint is at iteration 2"),
    ("a_row_value_edited", "metrics.jsonl rows 0..3 are not those the checkpoint was written after (edited?)"),
    ("a_row_value_edited_unfinished", "metrics.jsonl rows 0..1 are not those the checkpoint was written after (edited?)"),
])
def test_the_loaders_refuse_what_the_runner_refuses(tmp_path, capsys, monkeypatch, fake, case, needle):
    """load_run raises Damaged and load_runs skips the folder with one warning naming it, with the
    runner's own words (exit 5), for each inconsistency a hand or a copy makes; nothing is written."""
    from mjx_mips.experiment.results import load_run

    out = tmp_path / "a"
    unfinished = case in ("rows_short_of_the_checkpoint", "a_row_value_edited_unfinished")
    folder = killed_run(capsys, monkeypatch, out) if unfinished else finished_run(capsys, out)
    if case == "epsilon_edited":
        _edit_config(folder, "epsilon: 0.5", "epsilon: 0.7")
    elif case == "batch_deleted":
        _edit_config(folder, "batch: 8\n", "")
    elif case == "summary_of_another_run":
        other = finished_run(capsys, tmp_path / "b")
        (folder / "summary.json").write_bytes((other / "summary.json").read_bytes())
    elif case == "checkpoint_of_another_seed":
        other = finished_run(capsys, tmp_path / "b", "seed=1")
        other = other.parent / "seed1"
        (folder / "checkpoint.npz").write_bytes((other / "checkpoint.npz").read_bytes())
    elif case == "rows_short_of_the_checkpoint":
        _truncate_rows(folder, 1)
    else:
        _edit_row_value(folder)
    before = files(tmp_path)
    with pytest.raises(Damaged) as e:
        load_run(folder)
    assert needle in str(e.value) and "\n" not in str(e.value)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert load_runs(out).empty
    assert [str(w.message) for w in caught] == [f"load_runs: skipped {folder}: {e.value}"]
    fake.clear()
    one_line(cli_run(capsys, *ARGS, f"out={out}"), 5, needle)
    assert files(tmp_path) == before and fake == []


def test_a_committed_run_with_a_wrong_typed_setting_is_one_line(tmp_path):
    """A format-1 checkpoint holds no configuration to compare config.yaml with (the runs committed
    in results/): a setting of the wrong type is then named by load_run, in one line."""
    from _committed import copy_committed_run
    from mjx_mips.experiment.results import load_run

    folder = tmp_path / "viapoint" / "mi_em_blend" / "seed0"
    copy_committed_run("cpu_runs", "viapoint/mi_em_blend/seed0", folder)
    assert load_run(folder).iteration == 40
    text = (folder / "config.yaml").read_text()
    for old, new, needle in [("mi:\n  n_bins: auto\n  miller_madow: false\n", "mi: x\n", "mi='x': must be a mapping of its settings"),
                             ("batch: 256", "batch: many", "batch='many': must be an integer")]:
        assert old in text
        (folder / "config.yaml").write_text(text.replace(old, new))
        with pytest.raises(Damaged) as e:
            load_run(folder)
        assert f"config.yaml holds a setting this version does not accept: {needle}" in str(e.value), str(e.value)
        assert "\n" not in str(e.value)
        (folder / "config.yaml").write_text(text)


# --------------------------------------------------------------------------- items 8 and 10: kills during the swap


# point -> which run the folder holds afterwards: the old one, or the new one (its first checkpoint
# was written before the kill, so overwrite=true had replaced the old one from then on)
SWAP_POINTS = {
    "before-partial-config": "old",
    "before-old-out": "new",
    "before-partial-in": "new",
    "before-old-deleted": "new",
    "old-half-deleted": "new",
    "after-old-deleted": "new",
}
WRITE_POINTS = {"in-checkpoint-write": "new", "in-summary-write": "new", "in-owner-write": "old"}
KILLS = [(p, "KILL") for p in SWAP_POINTS | WRITE_POINTS] + [(p, "INT") for p in SWAP_POINTS]


@pytest.fixture(scope="module")
def killed_swaps(tmp_path_factory):
    """One old, finished run per kill, then each overwritten with overwrite=true by a process
    killed (SIGKILL) or interrupted (SIGINT) at its point; all processes at once."""
    import shutil

    root = tmp_path_factory.mktemp("swaps")
    template = root / "template"
    with pytest.MonkeyPatch.context() as mp:
        patch(mp)
        assert cli.main([*ARGS, f"out={template}"]) == 0
    results = {}
    for start in range(0, len(KILLS), 4):  # four processes at a time
        procs = {}
        for point, sig in KILLS[start:start + 4]:
            out = root / f"{point}-{sig}"
            shutil.copytree(template, out)
            cmd = [sys.executable, str(HERE / "_fake_cli.py"), "--kill", point, sig, "--", *ARGS, "overwrite=true", f"out={out}"]
            procs[point, sig] = (out, subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV, cwd=out))
        for key, (out, proc) in procs.items():
            _, err = proc.communicate(timeout=600)
            results[key] = (out, proc.returncode, err)
    return template / "synthetic" / "mi_em" / "seed0", results


@pytest.mark.slow
@pytest.mark.parametrize("point, sig", KILLS)
def test_a_kill_at_any_step_of_the_swap_is_repaired_by_the_next_start(killed_swaps, capsys, fake, point, sig):
    old, results = killed_swaps
    out, code, err = results[point, sig]
    folder = out / "synthetic" / "mi_em" / "seed0"
    if sig == "KILL":
        assert code == -signal.SIGKILL, err
    else:  # Ctrl-C: one line, and the interrupted swap is finished or undone before the process exits
        assert code == 130 and err.strip().splitlines() == ["interrupted; rerun the same command to resume"], err
        assert sorted(p.name for p in folder.parent.iterdir()) == ["seed0", "seed0.lock"]
    status, lines = cli_run(capsys, *ARGS, f"out={out}")  # the same command without overwrite=true
    assert status == 0, lines
    assert sorted(p.name for p in folder.parent.iterdir()) == ["seed0", "seed0.lock"]  # no .old, .partial, temp file
    assert not [p for p in folder.iterdir() if p.name.startswith(".")]
    run_id = yaml.safe_load((folder / "config.yaml").read_text())["run_id"]
    assert [r["iteration"] for r in rows(folder)] == [0, 1, 2, 3] and {r["run_id"] for r in rows(folder)} == {run_id}
    assert json.loads((folder / "summary.json").read_text())["run_id"] == run_id
    expected = (SWAP_POINTS | WRITE_POINTS)[point]
    if expected == "old":
        assert files(folder) == files(old) and "finished already" in lines[0]
    else:
        assert run_id != yaml.safe_load((old / "config.yaml").read_text())["run_id"]
        strip = lambda rs: [{k: v for k, v in r.items() if k not in ("run_id", "t_rollout_ms", "t_update_ms", "t_iter_ms")} for r in rs]  # noqa: E731
        assert strip(rows(folder)) == strip(rows(old))  # the same configuration: the same numbers


# --------------------------------------------------------------------------- keep_checkpoints=true


def test_kept_checkpoints_are_the_states_of_shorter_runs_and_survive_a_resume(tmp_path, capsys, monkeypatch, fake):
    """keep_checkpoints=true keeps every checkpoint as checkpoints/it<iteration>.npz: the one after
    2 iterations holds the state a separate 2-iteration run ends with (the search is deterministic
    given the seed), a killed run resumed keeps the earlier ones, and the finished folder passes
    the checks a rerun makes before it skips it."""
    from mjx_mips.experiment.store import read_checkpoint

    patch(monkeypatch, interrupt_at=3)
    assert cli_run(capsys, *ARGS, "keep_checkpoints=true", f"out={tmp_path / 'kept'}")[0] == 130
    patch(monkeypatch)
    run = tmp_path / "kept" / "synthetic" / "mi_em" / "seed0"
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == ["it00002.npz"]
    assert cli_run(capsys, *ARGS, "keep_checkpoints=true", f"out={tmp_path / 'kept'}")[0] == 0  # resumed at 2
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == ["it00002.npz", "it00004.npz"]
    assert (run / "checkpoints" / "it00004.npz").read_bytes() == (run / "checkpoint.npz").read_bytes()
    short_args = [a if a != "iterations=4" else "iterations=2" for a in ARGS]
    assert cli_run(capsys, *short_args, f"out={tmp_path / 'short'}")[0] == 0
    short = tmp_path / "short" / "synthetic" / "mi_em" / "seed0"
    kept, alone = read_checkpoint(run / "checkpoints" / "it00002.npz"), read_checkpoint(short / "checkpoint.npz")
    assert kept.iteration == alone.iteration == 2
    assert kept.arrays.keys() == alone.arrays.keys()
    for name in kept.arrays:
        np.testing.assert_array_equal(kept.arrays[name], alone.arrays[name], err_msg=name)
    status, lines = cli_run(capsys, *ARGS, f"out={tmp_path / 'kept'}")  # keep_checkpoints is not identity
    assert status == 0 and "finished already" in lines[-1], lines
    assert not (short / "checkpoints").exists()


def test_a_seed_folder_that_is_a_link_is_overwritten_every_time(tmp_path, capsys, fake):
    """seed0 a symbolic link to a run kept elsewhere: overwrite=true puts the new run in a folder
    of its own in place of the link, removes the link (never what it points at), and does so
    again the second time (the link left as seed0.old used to stop every later start, exit 6)."""
    kept = finished_run(capsys, tmp_path / "elsewhere")
    before = files(kept)
    link = tmp_path / "runs" / "synthetic" / "mi_em" / "seed0"
    link.parent.mkdir(parents=True)
    link.symlink_to(kept, target_is_directory=True)
    assert cli_run(capsys, *ARGS, f"out={tmp_path / 'runs'}")[0] == 0  # finished: skipped, through the link
    for _ in range(2):
        assert cli_run(capsys, *ARGS, "overwrite=true", f"out={tmp_path / 'runs'}")[0] == 0
        assert not link.is_symlink() and link.is_dir() and [r["iteration"] for r in rows(link)] == [0, 1, 2, 3]
        assert sorted(p.name for p in link.parent.iterdir()) == ["seed0", "seed0.lock"]
    assert files(kept) == before
