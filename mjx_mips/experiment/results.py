"""Runs as a table: every run folder under a results root, one row per (run, iteration).

    from mjx_mips.experiment.results import load_runs
    df = load_runs("runs")                                  # a pandas DataFrame
    df[df.iteration == df.iteration.max()].groupby(["task", "label"]).mean_traj_reward.describe()

Columns: task, label, seed (from the folder), the run's settings from its config.yaml flattened
("method" is the method's name, "method.epsilon" its settings, "mi.n_bins" the estimator's;
older flat config files keep their keys), then iteration, rollouts and every metric of
metrics.jsonl. `mean_ci`, `value_at` and `iterations_to` are the statistics the tables use.
"""
from __future__ import annotations

import json
import math
import pathlib

import numpy as np

_FOLDER = ("task", "label", "seed")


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


def _read_rows(path: pathlib.Path) -> list[dict]:
    rows = []
    for line in path.read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except ValueError:
            break  # a torn last line of a run that is still going
    return rows


def load_runs(root) -> "pandas.DataFrame":
    """Every run folder <root>/<task>/<label>/seed<k>/ with a metrics.jsonl. -> DataFrame (empty if none)."""
    import pandas as pd
    import yaml

    frames = []
    for metrics in sorted(pathlib.Path(root).glob("*/*/seed*/metrics.jsonl")):
        folder = metrics.parent
        rows = _read_rows(metrics)
        if not rows:
            continue
        config = {}
        if (folder / "config.yaml").exists():
            config = _flatten(yaml.safe_load((folder / "config.yaml").read_text()) or {})
        ident = {"task": folder.parent.parent.name, "label": folder.parent.name, "seed": int(folder.name[4:])}
        df = pd.DataFrame(rows)
        for k, v in ({k: v for k, v in config.items() if k not in _FOLDER} | ident).items():
            df[k] = v
        frames.append(df)
    if not frames:
        return pd.DataFrame(columns=[*_FOLDER, "iteration"])
    df = pd.concat(frames, ignore_index=True)
    first = [c for c in (*_FOLDER, "method", "iteration", "rollouts") if c in df.columns]
    return df[first + [c for c in df.columns if c not in first]]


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
