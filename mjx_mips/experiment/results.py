"""Runs as data: one run folder as a `Run`, every run under a root as a table.

    from mjx_mips.experiment.results import load_run, load_runs
    run = load_run("runs/viapoint/mi_em/seed0")     # settings, metrics, the learned ProMP
    run.promp.mu_w, run.iteration, run.metrics.mean_traj_reward.iloc[-1]
    df = load_runs("runs")                           # a pandas DataFrame, one row per (run, iteration)
    df[df.iteration == df.iteration.max()].groupby(["task", "label"]).mean_traj_reward.describe()

`load_runs` columns: task, label, seed (config.yaml's), the run's settings from its config.yaml
flattened ("method" is the method's name, "method.epsilon" its settings, "mi.n_bins" the
estimator's), then iteration, rollouts and every metric of metrics.jsonl. Folders that are not
runs (the runner's own `.partial` / `.old` staging folders, folders whose seed part is not a
number) and runs the runner would refuse (`store.read_run`: a file that does not parse, a
config.yaml edited since the checkpoint or of another folder, a summary or rows of another run,
edited rows, rows short of the checkpoint or past the configured iterations, a setting of a type
or value this version refuses, a finished run that is not whole or whose summary's final values are
not its last row's) are skipped, each with one warning naming it and why (`strict=True` raises
Damaged instead). `mean_ci`, `value_at` and `iterations_to` are the statistics the tables use.

A root packed by `python sweeps/pack.py` (results/cpu_runs.zip beside where results/cpu_runs
was) is read under either name, the folder's or the archive's, and so is a run of it
(`load_run("results/cpu_runs/viapoint/mi_em/seed0")`), checked as a folder is (experiment/packed.py).
Its table reads in a fraction of a second: `load_runs("results/cpu_runs.parquet")` (tables.py).
"""
from __future__ import annotations

import math
import os
import pathlib
import warnings
from typing import Any, NamedTuple

import numpy as np

from mjx_mips.experiment.packed import PackedPath, archives_beside, locate
from mjx_mips.experiment.tables import is_csv_table, is_table, read_table
from mjx_mips.experiment.store import SEED_FOLDER, Damaged, NotARun, RunError, experiment_of, read_run, restore_state

_FOLDER = ("task", "label", "seed")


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


def _constant_column(value, n: int):
    """A column of n rows that all hold `value`. A scalar broadcasts as it is; a list, tuple or
    mapping (an unknown method's setting, which `store.check_settings` cannot check) is one value
    per row, not spread over the rows (pandas would, or fail on a length that differs)."""
    if isinstance(value, (list, tuple, dict, set)):
        import pandas as pd

        return pd.Series([value] * n, dtype=object)
    return value


def load_run(folder) -> Run:
    """Load one run folder <out>/<task>/<label>/seed<k> (see `Run`), checked as the runner checks
    it (`store.read_run`). Raises NotARun for a folder that is not a run or has no checkpoint yet,
    Damaged for damaged or inconsistent files; each message is one line naming the folder."""
    import pandas as pd

    from mjx_mips.experiment.train import method_of
    from mjx_mips.tasks import get_task

    files = read_run(folder, in_place=False)  # one run, wherever it was copied: its files say what it is
    if files.checkpoint is None:
        why = ("finished, but its checkpoint.npz was removed (runs committed in results/ keep only their rows: "
               "load_runs reads them)") if files.summary is not None else \
            "has no checkpoint.npz yet (a run writes its first after checkpoint_every iterations)"
        raise NotARun(f"{files.folder} {why}")
    exp, ckpt = experiment_of(files), files.checkpoint
    task = get_task(exp.run.task)
    initial = task.init_promp()
    state = restore_state(ckpt, method_of(exp, task).init(initial), files.folder / "checkpoint.npz")
    rows = files.rows[: ckpt.iteration]
    metrics = pd.DataFrame(rows) if rows else pd.DataFrame(columns=["iteration"])
    return Run(files.folder, exp, files.config, metrics, files.summary, state.promp, ckpt.iteration, initial, task)


def _run_frames(root: pathlib.Path, strict: bool):
    """(DataFrame of one run's rows) for every run folder <root>/<task>/<label>/seed<k>."""
    import pandas as pd

    def skip(folder, why):
        why = why.removeprefix(f"{folder}: ")  # named once
        if strict:
            raise Damaged(f"load_runs(strict=True): {folder} is not a loadable run: {why}")
        warnings.warn(f"load_runs: skipped {folder}: {why}", stacklevel=3)

    for folder in sorted(p for p in root.glob("*/*/*") if p.is_dir()):
        if SEED_FOLDER.match(folder.name) is None:
            why = {"partial": "a fresh run before its first checkpoint", "old": "a run being replaced (overwrite=true)"}
            skip(folder, why.get(folder.suffix.lstrip("."), "not a run folder (its name is not seed<number>)"))
            continue
        try:
            files = read_run(folder)
        except RunError as e:
            skip(folder, str(e).splitlines()[0])
            continue
        if not files.rows:
            continue
        df = pd.DataFrame(files.rows)
        for k, v in ({k: v for k, v in _flatten(files.config).items() if k not in _FOLDER} | files.identity).items():
            df[k] = _constant_column(v, len(df))
        yield df


def load_runs(root, strict: bool = False) -> "pandas.DataFrame":
    """Every run folder <root>/<task>/<label>/seed<k>/ with metrics, each checked as the runner
    checks it (`store.read_run`). -> DataFrame (empty if the root holds none). Folders that are
    not runs or are damaged are skipped with a warning each naming it and why; strict=True raises
    Damaged at the first instead. A packed root reads as its folder did (`packed.locate`: the
    folder's name or its archive's), and a table sweeps/pack.py wrote (<root>.parquet) as the
    DataFrame it holds, which is this one of the root it was packed from, checked against its
    <root>.meta.json (`tables.read_table`). A folder on disk with an archive beside it is read,
    with a warning that the archive is not. A path that is none of these (missing, a file that is
    not an archive or a table, the table's CSV copy) raises NotARun, strict or not: an empty
    table would read as a root without runs."""
    if is_table(root):
        try:
            return read_table(root)
        except (OSError, ValueError, KeyError, TypeError) as e:  # pyarrow's ArrowInvalid is a ValueError
            raise Damaged(f"{root} is not a table of runs ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''})") from None
    located = locate(root)
    if is_csv_table(root) and not isinstance(located, PackedPath) and os.path.lexists(located):
        raise NotARun(f"{root} is the CSV copy of a table: load_runs reads the table itself, "
                      f"{str(root)[: -len('.csv.gz')]}.parquet (the same rows, typed); pandas.read_csv reads this one")
    if not located.is_dir():
        there = located.exists() if isinstance(located, PackedPath) else os.path.lexists(located)
        raise NotARun(f"{root} is {'a file, not' if there else 'not there:'} a root of runs "
                      "(its folder, its archive .zip or .tar.xz, or its table .parquet)")
    if not isinstance(located, PackedPath):
        for archive in archives_beside(located):
            warnings.warn(f"load_runs: {archive} beside {root} is not read: the folder on disk is (an archive stands only "
                          f"for a folder that is not there); load_runs({str(archive)!r}) reads the archive", stacklevel=2)
    return runs_frame(located, strict)


def runs_frame(root, strict: bool = False) -> "pandas.DataFrame":
    """load_runs of a root already located (a folder on disk or a PackedPath), without its
    checks of the name: the DataFrame of its runs (empty if none)."""
    import pandas as pd

    frames = list(_run_frames(root, strict))
    if not frames:
        return pd.DataFrame(columns=[*_FOLDER, "iteration"])
    df = pd.concat(frames, ignore_index=True)
    first = [c for c in (*_FOLDER, "method", "iteration", "rollouts") if c in df.columns]
    return df[first + [c for c in df.columns if c not in first]]


def finished_only(df) -> "pandas.DataFrame":
    """The rows of the runs that ran all their iterations (a run still being written, or one
    stopped early, left out: its last rows would count as the end; so is a run whose config.yaml
    says no `iterations`, which only a hand-written one omits: nothing tells its end). -> df's rows
    of those runs."""
    if df.empty:
        return df
    if "iterations" not in df.columns:
        return df.iloc[:0]  # no run says how many iterations it has: none is known to be finished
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
