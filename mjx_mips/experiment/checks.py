"""A run folder read and checked: its layout, its metrics rows parsed, and the checks the runner
makes before it resumes or skips a run (`read_run`, the one checked reader every loader uses).
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import pathlib
import re
import zipfile
from typing import Any, NamedTuple

import yaml

from mjx_mips.experiment.checkpoint import Checkpoint, read_checkpoint
from mjx_mips.experiment.config import Experiment, identity_of
from mjx_mips.experiment.errors import Damaged, NotARun, damaged, why_damaged
from mjx_mips.experiment.files import read_regular
from mjx_mips.experiment.packed import PackedPath, locate

RUN_FILES = ("config.yaml", "metrics.jsonl", "checkpoint.npz", "summary.json")  # what a run folder holds
SEED_FOLDER = re.compile(r"^seed(\d+)$")  # a run's folder name
STAGING_SUFFIXES = (".partial", ".old")  # seed<k>.partial: a fresh run before its first checkpoint; .old: swapped out


def _flat(d: dict, prefix: str = "") -> dict:
    """{"method": {"epsilon": 1}} -> {"method.epsilon": 1}, for naming the values that differ."""
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out |= _flat(v, f"{prefix}{k}.")
        else:
            out[prefix + k] = v
    return out


def differences(saved: dict, mine: dict) -> list[str]:
    """"key=old->new" for every value that differs between two identities."""
    before, after = _flat(saved), _flat(mine)
    return [f"{k}={before.get(k)!r}->{after.get(k)!r}" for k in sorted(set(before) | set(after)) if before.get(k) != after.get(k)]


def row_bytes(row: dict) -> bytes:
    """A metrics row in one canonical spelling (its JSON, keys sorted): a row and the same row
    parsed back from metrics.jsonl spell the same (Python's floats print as they parse)."""
    return (json.dumps(row, sort_keys=True) + "\n").encode()


def rows_digest(rows: list[dict]) -> str:
    """sha256 of metrics rows (in `row_bytes`): what a checkpoint holds of the rows before it,
    so that a row edited after it was written is caught."""
    h = hashlib.sha256()
    for row in rows:
        h.update(row_bytes(row))
    return h.hexdigest()



def parse_metrics(path: pathlib.Path, run_id: str | None, torn_tail_ok: bool = True) -> list[dict]:
    """Every row of metrics.jsonl, checked: each complete line is a JSON object, the rows are the
    iterations 0, 1, 2, ... in order, and each carries `run_id` (format-1 runs: none). A last line
    without its newline (torn by a kill) is dropped if torn_tail_ok, else refused. Raises Damaged."""
    try:
        text = read_regular(path).decode("utf-8") if path.exists() else ""
    except (OSError, UnicodeDecodeError) as e:
        raise damaged(path, why_damaged(e)) from None
    lines = text.split("\n")
    if lines[-1] and not torn_tail_ok:
        raise damaged(path, f"line {len(lines)} is torn (no newline)")
    rows = []
    for n, line in enumerate(lines[:-1], 1):  # the part after the last newline is empty or torn
        try:
            row = json.loads(line)
        except ValueError:
            row = None
        if not (isinstance(row, dict) and row.get("iteration") == len(rows)):
            raise damaged(path, f"line {n} is not the row of iteration {len(rows)}")
        if row.get("run_id") != run_id:
            raise damaged(path, f"line {n} belongs to another run (run_id {row.get('run_id')!r}, the folder's is {run_id!r})")
        rows.append(row)
    return rows


def read_parsed(path: pathlib.Path, parse):
    """parse(path's bytes). Raises Damaged naming the file where it cannot be read or parsed."""
    try:
        return parse(read_regular(path))
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, yaml.YAMLError, UnicodeDecodeError) as e:
        raise damaged(path, why_damaged(e)) from None


def parse_yaml_mapping(data: bytes) -> dict:
    config = yaml.safe_load(data.decode("utf-8"))
    if not isinstance(config, dict):
        raise ValueError("not a mapping")
    return config


def parse_summary(data: bytes) -> dict:
    summary = json.loads(data.decode("utf-8"))
    if not isinstance(summary, dict) or not isinstance(summary.get("final"), dict):
        raise ValueError("no final metrics")
    return summary



def is_run_folder(path: pathlib.Path) -> bool:
    """A run's folder (or its staging or swapped-out folder): seed<k> holding a run's file."""
    name = next((path.name.removesuffix(x) for x in STAGING_SUFFIXES if path.name.endswith(x)), path.name)
    return bool(SEED_FOLDER.match(name)) and path.is_dir() and any((path / f).exists() for f in RUN_FILES)


def enclosing_run(path) -> pathlib.Path | None:
    """The run folder that path is or lies inside (its kept checkpoints' folder too), links
    followed, or None: where a file written would be among a run's own."""
    real = pathlib.Path(os.path.realpath(os.path.abspath(path)))
    return next((folder for folder in (real, *real.parents) if is_run_folder(folder)), None)



def check_checkpoint(ckpt: Checkpoint, config: dict, path: pathlib.Path, need_identity: bool = True) -> Checkpoint:
    """The checkpoint against its folder's config.yaml: written by this configuration (a
    config.yaml edited since, or one of another run, differs from what the checkpoint digested)
    and this run (run id), at an iteration in 1..iterations. need_identity=False accepts a
    format-1 file without a configuration (the runs committed in results/), which the runner
    does not resume. Raises Damaged."""
    saved = identity_of(config)
    if ckpt.identity is None and need_identity:
        raise damaged(path, "holds no configuration to check it against")
    if ckpt.identity is not None and ckpt.identity != saved:
        raise damaged(path, f"was written by another configuration ({', '.join(differences(ckpt.identity, saved))}; "
                       "config.yaml, written with it, says otherwise: one of the two was edited or replaced)")
    if ckpt.run_id != config.get("run_id"):
        raise damaged(path, f"belongs to another run (run_id {ckpt.run_id!r}, config.yaml's {config.get('run_id')!r})")
    total = config.get("iterations")
    if not (isinstance(total, int) and 0 < ckpt.iteration <= total):
        raise damaged(path, f"is at iteration {ckpt.iteration}, outside 1..{total}")
    return ckpt


def check_rows(rows: list[dict], ckpt: Checkpoint, path: pathlib.Path) -> list[dict]:
    """metrics.jsonl's rows against the checkpoint: they cover every iteration before it, and
    (format 3) those rows are the ones it was written after, unedited. Raises Damaged."""
    if len(rows) < ckpt.iteration:
        raise damaged(path, f"covers iterations 0..{len(rows) - 1} but the checkpoint is at iteration {ckpt.iteration}")
    if ckpt.rows_digest is not None and rows_digest(rows[: ckpt.iteration]) != ckpt.rows_digest:
        raise damaged(path, f"rows 0..{ckpt.iteration - 1} are not those the checkpoint was written after (edited?)")
    return rows


def check_finished(folder: pathlib.Path, config: dict, summary: dict, ckpt: Checkpoint | None, rows: list[dict]) -> None:
    """A finished run is whole: its summary of this run, its checkpoint at the last iteration and
    exactly one row per iteration, those the summary was written after (summaries with a
    rows_digest), the summary's final values those of the last row (`check_summary_final`) and
    the summary whole, written after this checkpoint (`check_summary`): checks the runner's skip
    of a finished run makes too. ckpt None: a finished run whose
    checkpoint was removed (most runs committed in results/ keep only their rows), which a reader
    accepts and the runner does not. Raises Damaged."""
    n = config.get("iterations")
    if summary.get("run_id") != config.get("run_id"):
        raise damaged(folder / "summary.json", f"belongs to another run (run_id {summary.get('run_id')!r}, "
                       f"config.yaml's {config.get('run_id')!r})")
    if ckpt is not None and ckpt.iteration != n:
        raise damaged(folder / "checkpoint.npz", f"is at iteration {ckpt.iteration}, not at the last one ({n}) of a finished run")
    if len(rows) != n:
        raise damaged(folder / "metrics.jsonl", f"holds {len(rows)} rows for the {n} iterations of a finished run")
    if ckpt is not None:
        check_rows(rows, ckpt, folder / "metrics.jsonl")
    if "rows_digest" in summary and rows_digest(rows) != summary["rows_digest"]:
        raise damaged(folder / "metrics.jsonl", "holds other rows than those its summary.json was written after (edited?)")
    check_summary_final(summary, rows, folder / "summary.json")  # first: it names the value edited
    check_summary(summary, ckpt, folder / "summary.json")


def summary_digest(summary: dict) -> str:
    """sha256 of a summary's every value but its `digest` (its JSON, keys sorted: a summary and the
    same one parsed back from summary.json spell the same), so that an edit of any of them, the
    final distribution's evaluation included, is caught as the rows' and the checkpoint's are."""
    rest = {k: v for k, v in summary.items() if k != "digest"}
    return hashlib.sha256(json.dumps(rest, sort_keys=True).encode()).hexdigest()


def check_summary(summary: dict, ckpt: Checkpoint | None, path: pathlib.Path) -> None:
    """summary.json whole (summaries written since they carry a digest): its digest holds (no
    value of it edited: the final distribution's evaluation, which no row holds, included), and it
    was written after this final checkpoint (`checkpoint_digest`, where the checkpoint is there).
    Summaries without a digest (older runs, those committed in results/) are accepted. Raises
    Damaged."""
    if "digest" in summary and summary_digest(summary) != summary["digest"]:
        raise damaged(path, "is damaged (its digest does not match its contents: edited?)")
    said = summary.get("checkpoint_digest")
    if said is not None and ckpt is not None and ckpt.digest is not None and said != ckpt.digest:
        raise damaged(path, "was written after another checkpoint than checkpoint.npz (replaced?)")


def _same_value(a: Any, b: Any) -> bool:
    """a == b, NaN equal to NaN: JSON spells a float as it parses back, so a value copied from
    one file to another is equal exactly, NaN included."""
    a_nan, b_nan = (isinstance(x, float) and math.isnan(x) for x in (a, b))
    return a_nan and b_nan if a_nan or b_nan else a == b


def check_summary_final(summary: dict, rows: list[dict], path: pathlib.Path) -> None:
    """summary.json's `final` holds the last metrics row's values (the runner copies them, its
    timings and run id left out), each exactly: the digests cover the rows, not the summary, so an
    edited final value (or NaN where the row is finite) would otherwise be read as the run's result.
    Raises Damaged naming the first value that differs."""
    last = rows[-1] if rows else {}
    for key, value in summary["final"].items():
        if key not in last:
            raise damaged(path, f"is damaged (its final {key}={value!r} is no value of the last metrics row)")
        if not _same_value(value, last[key]):
            raise damaged(path, f"is damaged (its final {key}={value!r} is not the last metrics row's {last[key]!r}: edited?)")


def check_rows_within(rows: list[dict], config: dict, path: pathlib.Path) -> None:
    """No metrics row of an iteration at or past config.yaml's `iterations`: the runner writes
    rows 0 .. iterations - 1 only, so one more is made up or appended (rows in order without
    duplicates are `parse_metrics`' check). A config.yaml without `iterations` (hand-written
    fixtures) has nothing to check against. Raises Damaged."""
    total = config.get("iterations")
    if isinstance(total, (int, float)) and not isinstance(total, bool) and len(rows) > total:
        raise damaged(path, f"holds a row of iteration {len(rows) - 1}, past the {total} iterations of its configuration")


def _experiment(config: dict, path: pathlib.Path) -> Experiment:
    """experiment_from_saved(config); what it refuses (a ConfigError, or the TypeError of a value
    it cannot even compare, such as a method name that is a list) raised as Damaged, one line."""
    from mjx_mips.experiment.config import experiment_from_saved
    from mjx_mips.validation import ConfigError

    try:
        return experiment_from_saved(config)
    except ConfigError as e:
        raise Damaged(f"{path} holds a setting this version does not accept: {e}") from None
    except (TypeError, ValueError, KeyError, AttributeError) as e:
        raise damaged(path, why_damaged(e)) from None


def check_settings(config: dict, path: pathlib.Path) -> None:
    """Every setting of config.yaml is one this version has, of an allowed type and value, as
    `experiment_of` (load_run) builds the run's Experiment: so a loader of rows alone (load_runs)
    refuses what load_run refuses, and a value like `chunk: abc` or `log: [1]` never reaches a
    table as data. A task or method name (a string) this version does not register is not refused
    here: a table needs the names, not their code (load_run, which needs the code, refuses it);
    the other settings are checked with the default task and method in their place (an unknown
    method's own settings then go unchecked). Raises Damaged."""
    from mjx_mips.experiment.config import DEFAULT_METHOD, RunSettings
    from mjx_mips.methods import method_names
    from mjx_mips.tasks import task_names

    probe = dict(config)
    if isinstance(probe.get("task"), str) and probe["task"] not in task_names():
        probe["task"] = RunSettings.task
    method = probe.get("method")
    if isinstance(method, dict) and isinstance(method.get("name"), str) and method["name"] not in method_names():
        probe["method"] = {"name": DEFAULT_METHOD}
    _experiment(probe, path)


def run_identity(config: dict, folder: pathlib.Path, in_place: bool = True) -> dict:
    """{task, label, seed} as the run's config.yaml says (the label: its `label`, else the
    folder's, which the runner named from the method and its variant). in_place: the folder must
    be <task>/<label>/seed<k> of its own configuration, else Damaged (copied or renamed into
    another's place, where a table of runs would count it as that run)."""
    here = {"task": folder.parent.parent.name, "label": folder.parent.name, "seed": folder.name[len("seed"):]}
    said = {"task": config.get("task"), "label": config.get("label") or here["label"], "seed": config.get("seed", 0)}
    wrong = [k for k in ("task", "label", "seed") if str(said[k]) != here[k]]
    if wrong and in_place:
        name = f"{said['task']}/{said['label']}/seed{said['seed']}"
        raise Damaged(f"{folder}: its config.yaml is the run {name} (its {' and '.join(wrong)} not the folder's: "
                      "copied or renamed)")
    return {"task": said["task"], "label": said["label"], "seed": int(said["seed"])}


class RunFiles(NamedTuple):
    """A run folder's files, read and checked against each other (`read_run`).

    folder: its path. config: config.yaml as written. identity: task, label, seed (config.yaml's).
    rows: metrics.jsonl's rows (an unfinished run's torn last line dropped). checkpoint: None
    before the first (and in a finished run whose checkpoint was removed). summary:
    summary.json, None while unfinished."""

    folder: pathlib.Path
    config: dict
    identity: dict
    rows: list[dict]
    checkpoint: Checkpoint | None
    summary: dict | None


def read_run(folder, in_place: bool = True) -> RunFiles:
    """Read a run folder <out>/<task>/<label>/seed<k> and check it as the runner does before it
    resumes or skips a run, without its lock and writing nothing (a run being written may be
    read): config.yaml parses, its settings are of allowed types and values (`check_settings`)
    and (in_place) it names this folder's run (`run_identity`; a run copied elsewhere on its own
    is read with in_place=False); the checkpoint's digest holds, and it was written by this
    configuration and run; the metrics rows are this run's, in order, unedited, cover the
    iterations before the checkpoint and none past the configured iterations
    (`check_rows_within`); a finished run is whole and its summary's final values are its last
    row's (`check_finished`). Raises NotARun (no folder, no config.yaml) or Damaged, one line
    naming the file and why. A run of a packed root is read from its archive (`packed.locate`),
    checked alike; it lies at <task>/<label>/seed<k> of the archive's root, as load_runs finds
    runs (an archive of a task's folder or of one run stands for no run: NotARun)."""
    folder = locate(folder)
    if isinstance(folder, PackedPath) and folder.member.count("/") != 2:  # as load_runs globs */*/* of a root
        raise NotARun(f"{folder} is not a run folder: an archive packs a root of runs, whose runs lie at "
                      "<task>/<label>/seed<k> inside it")
    if not folder.is_dir():
        raise NotARun(f"{folder} is not a run folder (not a directory)")
    path = folder / "config.yaml"
    if not path.is_file():
        raise NotARun(f"{folder} is not a run folder (no config.yaml)")
    config = read_parsed(path, parse_yaml_mapping)
    check_settings(config, path)
    identity = run_identity(config, folder, in_place)
    summary = read_parsed(folder / "summary.json", parse_summary) if (folder / "summary.json").exists() else None
    ckpt = None
    if (folder / "checkpoint.npz").exists():
        ckpt = check_checkpoint(read_checkpoint(folder / "checkpoint.npz"), config, folder / "checkpoint.npz", need_identity=False)
    rows = parse_metrics(folder / "metrics.jsonl", config.get("run_id"), torn_tail_ok=summary is None)
    check_rows_within(rows, config, folder / "metrics.jsonl")
    if summary is not None:
        check_finished(folder, config, summary, ckpt, rows)
    elif ckpt is not None:
        check_rows(rows, ckpt, folder / "metrics.jsonl")
    return RunFiles(folder, config, identity, rows, ckpt, summary)


def experiment_of(files: RunFiles) -> Experiment:
    """The Experiment a run's config.yaml describes (out= the folder's root). Raises Damaged,
    naming the value, where a setting is of the wrong type or not one this version accepts."""
    import dataclasses

    exp = _experiment(files.config, files.folder / "config.yaml")
    return dataclasses.replace(exp, run=dataclasses.replace(exp.run, out=str(files.folder.parent.parent.parent)))

