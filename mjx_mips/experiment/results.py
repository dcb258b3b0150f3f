"""Runs as data: one run folder as a `Run`, every run under a root as a table.

    from mjx_mips.experiment.results import load_run, load_runs
    run = load_run("runs/viapoint/mi_em/seed0")     # settings, metrics, the learned ProMP
    run.promp.mu_w, run.iteration, run.metrics.mean_traj_reward.iloc[-1]
    df = load_runs("runs")                           # a pandas DataFrame, one row per (run, iteration)
    df[df.iteration == df.iteration.max()].groupby(["task", "label"]).mean_traj_reward.describe()

`load_runs` columns: task, label, seed (from the folder), the run's settings from its config.yaml
flattened ("method" is the method's name, "method.epsilon" its settings, "mi.n_bins" the
estimator's), then iteration, rollouts and every metric of metrics.jsonl. Folders that are not
runs (the runner's own `.partial` / `.old` staging folders, folders whose seed part is not a
number) and damaged runs (a config.yaml or metrics.jsonl that does not parse, rows of another
run, a finished run without one row per iteration) are skipped, each with one warning naming it
and why (`strict=True` raises Damaged instead). `mean_ci`, `value_at` and `iterations_to` are
the statistics the tables use.
"""
from __future__ import annotations

import math
import pathlib
import re
import warnings
from typing import Any, NamedTuple

import numpy as np

from mjx_mips.experiment.store import Damaged, RunError, parse_metrics, read_checkpoint, restore_state

_FOLDER = ("task", "label", "seed")
_SEED_FOLDER = re.compile(r"^seed(\d+)$")


class NotARun(RunError):
    """A folder that is not a run folder, or lacks what was asked of it; the message names it."""

    exit_status = 2


class Run(NamedTuple):
    """One run folder, loaded.

    folder: its path. experiment: the settings it ran with (`Experiment`: .run, .mi, .method,
    .params). config: config.yaml as written. metrics: DataFrame, one row per iteration done.
    summary: summary.json (None while unfinished). promp: the search distribution (`ProMP`) at the
    last checkpoint, after `iteration` iterations: the learned one when finished (iteration =
    iterations). initial_promp: the task's initial distribution. task: the TaskSpec.
    """

    folder: pathlib.Path
    experiment: Any
    config: dict
    metrics: "pandas.DataFrame"
    summary: dict | None
    promp: Any
    iteration: int
    initial_promp: Any
    task: Any

    @property
    def finished(self) -> bool:
        return self.summary is not None


def _flatten(config: dict) -> dict:
    out = {}
    for k, v in config.items():
        if isinstance(v, dict):
            if k == "method" and "name" in v:
                out["method"] = v["name"]
            out |= {f"{k}.{kk}": vv for kk, vv in v.items() if not (k == "method" and kk == "name")}
        else:
            out[k] = v
    return out


def _read_config(folder: pathlib.Path) -> dict:
    """config.yaml of a run folder as a mapping. Raises NotARun (none) or Damaged."""
    import yaml

    path = folder / "config.yaml"
    if not path.is_file():
        raise NotARun(f"{folder} is not a run folder (no config.yaml)")
    try:
        config = yaml.safe_load(path.read_bytes().decode("utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
        raise Damaged(f"{path} is damaged ({type(e).__name__})") from None
    if not isinstance(config, dict):
        raise Damaged(f"{path} is damaged (not a mapping)")
    return config


def _read_summary(folder: pathlib.Path) -> dict | None:
    import json

    path = folder / "summary.json"
    if not path.exists():
        return None
    try:
        summary = json.loads(path.read_bytes().decode("utf-8"))
    except (OSError, ValueError) as e:
        raise Damaged(f"{path} is damaged ({type(e).__name__})") from None
    if not isinstance(summary, dict):
        raise Damaged(f"{path} is damaged (not an object)")
    return summary


def load_run(folder) -> Run:
    """Load one run folder <out>/<task>/<label>/seed<k> (see `Run`). Raises NotARun for a folder
    that is not a run or has no checkpoint yet, Damaged for damaged files; each message is one
    line naming the folder."""
    import dataclasses

    import pandas as pd

    from mjx_mips.experiment.config import experiment_from_saved
    from mjx_mips.methods import get_method
    from mjx_mips.tasks import get_task

    folder = pathlib.Path(folder)
    if not folder.is_dir():
        raise NotARun(f"{folder} is not a run folder (not a directory)")
    config = _read_config(folder)
    exp = experiment_from_saved(config)
    exp = dataclasses.replace(exp, run=dataclasses.replace(exp.run, out=str(folder.parent.parent.parent)))
    rows = parse_metrics(folder / "metrics.jsonl", config.get("run_id"))
    ckpt_path = folder / "checkpoint.npz"
    if not ckpt_path.exists():
        raise NotARun(f"{folder} has no checkpoint.npz yet (a run writes its first after checkpoint_every iterations)")
    ckpt = read_checkpoint(ckpt_path)
    task = get_task(exp.run.task)
    initial = task.init_promp()
    method = get_method(exp.method)(exp.params, exp.run.batch, task.n_weights)
    state = restore_state(ckpt, method.init(initial), ckpt_path)
    metrics = pd.DataFrame(rows[: ckpt.iteration] if rows else [], columns=None if rows else ["iteration"])
    return Run(folder, exp, config, metrics, _read_summary(folder), state.promp, ckpt.iteration, initial, task)


def _identity(config: dict, folder: pathlib.Path) -> dict:
    """{task, label, seed} as the run's config.yaml says (the label: its `label`, else the folder's,
    which the runner named from the method and its variant); a folder that is not
    <task>/<label>/seed<k> of its own configuration (copied or renamed into another's place)
    raises Damaged."""
    here = {"task": folder.parent.parent.name, "label": folder.parent.name, "seed": folder.name[len("seed"):]}
    said = {"task": config.get("task"), "label": config.get("label") or here["label"], "seed": config.get("seed", 0)}
    wrong = [k for k in ("task", "label", "seed") if str(said[k]) != here[k]]
    if wrong:
        name = f"{said['task']}/{said['label']}/seed{said['seed']}"
        raise Damaged(f"its config.yaml is the run {name} (its {' and '.join(wrong)} not the folder's: copied or renamed)")
    return {"task": said["task"], "label": said["label"], "seed": int(said["seed"])}


def _run_frames(root: pathlib.Path, strict: bool):
    """(DataFrame of one run's rows) for every run folder <root>/<task>/<label>/seed<k>."""
    import pandas as pd

    def skip(folder, why):
        if strict:
            raise Damaged(f"load_runs(strict=True): {folder} is not a loadable run: {why}")
        warnings.warn(f"load_runs: skipped {folder}: {why}", stacklevel=3)

    for folder in sorted(p for p in root.glob("*/*/*") if p.is_dir()):
        m = _SEED_FOLDER.match(folder.name)
        if m is None:
            why = {"partial": "a fresh run before its first checkpoint", "old": "a run being replaced (overwrite=true)"}
            skip(folder, why.get(folder.suffix.lstrip("."), "not a run folder (its name is not seed<number>)"))
            continue
        try:
            config = _read_config(folder)
            ident = _identity(config, folder)
            finished = (folder / "summary.json").exists()
            # a finished run's rows are whole: one per iteration, none torn
            rows = parse_metrics(folder / "metrics.jsonl", config.get("run_id"), torn_tail_ok=not finished)
            if finished and len(rows) != config.get("iterations"):
                raise Damaged(f"{folder / 'metrics.jsonl'} holds {len(rows)} rows for the {config.get('iterations')} "
                              "iterations of a finished run")
        except RunError as e:
            skip(folder, str(e).splitlines()[0])
            continue
        if not rows:
            continue
        df = pd.DataFrame(rows)
        for k, v in ({k: v for k, v in _flatten(config).items() if k not in _FOLDER} | ident).items():
            df[k] = v
        yield df


def load_runs(root, strict: bool = False) -> "pandas.DataFrame":
    """Every run folder <root>/<task>/<label>/seed<k>/ with metrics. -> DataFrame (empty if none).
    Folders that are not runs or are damaged are skipped with a warning each; strict=True raises
    Damaged at the first instead."""
    import pandas as pd

    frames = list(_run_frames(pathlib.Path(root), strict))
    if not frames:
        return pd.DataFrame(columns=[*_FOLDER, "iteration"])
    df = pd.concat(frames, ignore_index=True)
    first = [c for c in (*_FOLDER, "method", "iteration", "rollouts") if c in df.columns]
    return df[first + [c for c in df.columns if c not in first]]


def finished_only(df) -> "pandas.DataFrame":
    """The rows of the runs that ran all their iterations (a run still being written, or one
    stopped early, left out: its last rows would count as the end). -> df's rows of those runs."""
    if df.empty:
        return df
    last = df.groupby(["task", "label", "seed"]).iteration.transform("max")
    return df[last + 1 == df.iterations]


def mean_ci(values) -> tuple[float, float]:
    """Mean and half-width of the 95% Student-t confidence interval. n = 1 gives a NaN width."""
    from scipy import stats  # its t quantiles are exact

    x = np.asarray(values, dtype=np.float64)
    n = x.size
    if n < 2:
        return float(x.mean()), math.nan
    return float(x.mean()), float(stats.t.ppf(0.975, n - 1) * x.std(ddof=1) / math.sqrt(n))


def value_at(run: "pandas.DataFrame", metric: str, count: int) -> float:
    """The metric after `count` iterations (1-based) of one run's rows; the last row if the run is shorter."""
    rows = run.sort_values("iteration")
    return float(rows[metric].iloc[min(count, len(rows)) - 1])


def iterations_to(run: "pandas.DataFrame", metric: str, threshold: float, after: int = 0) -> int | None:
    """Iterations from `after` until `metric` first reaches `threshold` (1 if it does at iteration
    `after` itself), in one run's rows; None if never."""
    rows = run[run.iteration >= after].sort_values("iteration")
    hit = rows[rows[metric] >= threshold]
    return None if hit.empty else int(hit.iteration.iloc[0]) - after + 1
