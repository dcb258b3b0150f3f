"""Run policy search to completion: compile, iterate, log, checkpoint, resume.

A run owns the folder <out>/<task>/<label>/seed<k>/:
    config.yaml      the resolved configuration (written first)
    metrics.jsonl    one JSON line per iteration
    checkpoint.npz   search state + iteration, every `checkpoint_every` iterations
    summary.json     written last: its presence marks a finished run
Every file is replaced atomically (temp file + fsync + rename), so a run killed at any instant
leaves either the old or the new version, never a torn one. Rerunning the same command resumes
from the checkpoint; because iteration i always uses the key fold_in(PRNGKey(seed), i), the
resumed run's metrics equal an uninterrupted run's (bitwise on the CPU).

With n_seeds = S > 1 the S seeds run as one program (`make_search(..., n_seeds=S)`): one
compilation, one simulation call per phase for all seeds, and still one folder per seed, each
written as if its seed had run alone (the phase timings are the group's).
"""
from __future__ import annotations

import io
import json
import math
import os
import pathlib
import shutil
import sys
import time
from typing import Callable

import jax
import numpy as np
import yaml

from mjx_mips import backend
from mjx_mips.experiment.config import Experiment, identity_of
from mjx_mips.search import Search, iteration_keys, seed_keys
from mjx_mips.validation import ConfigError

TIMING_KEYS = ("t_rollout_ms", "t_update_ms", "t_iter_ms")


class RunError(RuntimeError):
    """The run cannot go on (e.g. every rollout diverged); the message says why."""


def run_dir(exp: Experiment) -> pathlib.Path:
    return pathlib.Path(exp.run.out) / exp.run.task / exp.label / f"seed{exp.run.seed}"


def atomic_write(path: pathlib.Path, data: bytes) -> None:
    """Write data to path so that readers see the old or the new file, never a partial one."""
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _saved_identity(folder: pathlib.Path) -> dict | None:
    path = folder / "config.yaml"
    if not path.exists():
        return None
    return identity_of(yaml.safe_load(path.read_text()))


def save_checkpoint(folder: pathlib.Path, state, iteration: int) -> None:
    leaves = [np.asarray(x) for x in jax.tree.leaves(state)]
    buf = io.BytesIO()
    np.savez(buf, iteration=np.asarray(iteration), **{f"leaf{i}": x for i, x in enumerate(leaves)})
    atomic_write(folder / "checkpoint.npz", buf.getvalue())


def load_checkpoint(folder: pathlib.Path, like_state):
    """Restore a state saved by save_checkpoint into the structure of like_state. -> (state, iteration)."""
    with np.load(folder / "checkpoint.npz") as z:
        iteration = int(z["iteration"])
        leaves, treedef = jax.tree.flatten(like_state)
        saved = [z[f"leaf{i}"] for i in range(len(leaves))]
    for new, old in zip(saved, leaves):
        if np.shape(new) != np.shape(old):
            raise RunError(f"{folder}/checkpoint.npz does not match this configuration; pass overwrite=true")
    restored = [jax.numpy.asarray(x, dtype=np.asarray(old).dtype) for x, old in zip(saved, leaves)]
    return jax.tree.unflatten(treedef, restored), iteration


def read_metrics(folder: pathlib.Path) -> list[dict]:
    path = folder / "metrics.jsonl"
    if not path.exists():
        return []
    rows = []
    for line in path.read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            break  # a line torn by a kill mid-append: everything after it is redone
    return rows


def _to_python(metrics: dict) -> dict:
    out = {}
    for k, v in metrics.items():
        v = np.asarray(v)
        out[k] = int(v) if np.issubdtype(v.dtype, np.integer) else float(v)
    return out


def _to_python_seeds(metrics: dict, n_seeds: int) -> list[dict]:
    """Metrics of S seeds ([S] arrays, or scalars for one) -> one plain dict per seed."""
    if n_seeds == 1:
        return [_to_python(metrics)]
    return [_to_python({k: np.asarray(v)[s] for k, v in metrics.items()}) for s in range(n_seeds)]


def _check_finite(row: dict, iteration: int) -> None:
    for k, v in row.items():
        if isinstance(v, float) and not math.isfinite(v):
            raise RunError(f"metric {k} is {v} at iteration {iteration}: refusing to log a non-finite number")


def prepare(exp: Experiment) -> tuple[pathlib.Path, str]:
    """Decide what to do with the run folder: -> (folder, "skip" | "resume" | "fresh").

    Raises ConfigError when the folder holds a run of another configuration and overwrite is off,
    so that nothing is written over existing results by accident.
    """
    folder = run_dir(exp)
    saved = _saved_identity(folder)
    if saved is not None and not exp.run.overwrite:
        mine = exp.identity()
        if saved != mine:
            before = _flat(saved)
            diff = [f"{k}={before.get(k)!r}->{v!r}" for k, v in _flat(mine).items() if before.get(k) != v]
            raise ConfigError(
                "out", exp.run.out,
                f"{folder} holds a run with another configuration ({', '.join(diff)}); "
                "pass overwrite=true to replace it or choose another out= or label=",
            )
        if (folder / "summary.json").exists():
            return folder, "skip"
        if (folder / "checkpoint.npz").exists():
            return folder, "resume"
    return folder, "fresh"


def _flat(d: dict, prefix: str = "") -> dict:
    """{"method": {"epsilon": 1}} -> {"method.epsilon": 1}, for naming the values that differ."""
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out |= _flat(v, f"{prefix}{k}.")
        else:
            out[prefix + k] = v
    return out


class Progress:
    """One status line on stderr, redrawn in place on a terminal, every ~10% otherwise."""

    def __init__(self, name: str, total: int, enabled: bool):
        self.name, self.total, self.enabled = name, total, enabled
        self.tty = sys.stderr.isatty()

    def update(self, i: int, row: dict) -> None:
        if not self.enabled:
            return
        done = i + 1
        if not self.tty and done % max(1, self.total // 10) and done != self.total:
            return
        line = (
            f"[{self.name}] it {done}/{self.total}  reward {row['mean_reward']:.4g}  "
            f"mean-traj {row['mean_traj_reward']:.4g}  success {row['success_rate']:.2f}  "
            f"{row['t_iter_ms']:.0f} ms/it"
        )
        end = "\n" if not self.tty or done == self.total else ""
        print(("\r" if self.tty else "") + line, end=end, file=sys.stderr, flush=True)


def _name(exp: Experiment) -> str:
    return f"{exp.run.task}/{exp.label}/seed{exp.run.seed}"


def _summary(exp: Experiment, last: dict, compile_s: float, wall_s: float) -> dict:
    return {
        "task": exp.run.task,
        "method": exp.method,
        "label": exp.label,
        "seed": exp.run.seed,
        "batch": exp.run.batch,
        "iterations": exp.run.iterations,
        "device": jax.devices()[0].device_kind,
        "backend": jax.default_backend(),
        "versions": backend.versions(),
        "compile_s": compile_s,  # includes one rollout phase's run
        "wall_s_this_session": wall_s,
        "final": {k: v for k, v in last.items() if k not in TIMING_KEYS},
        "date": time.strftime("%Y-%m-%d"),
    }


def seeds_to_run(exp: Experiment, quiet: bool = False) -> tuple[list[Experiment], list[dict]]:
    """The seeds of exp's group that are not finished yet, and the summaries of those that are.
    Raises ConfigError when a seed's folder holds a run of another configuration."""
    todo, done = [], []
    for s in range(exp.run.seed, exp.run.seed + exp.run.n_seeds):
        one = exp.for_seed(s)
        folder, mode = prepare(one)
        if mode == "skip":
            if not quiet:
                print(f"[{_name(one)}] finished already: {folder} (overwrite=true redoes it)", file=sys.stderr)
            done.append(json.loads((folder / "summary.json").read_text()))
        else:
            todo.append(one)
    return todo, done


def execute(exp: Experiment, make: Callable[[int], Search]) -> list[dict]:
    """Run (or resume, or skip) every seed of exp. make(n_seeds) -> the Search for that many
    seeds (built only if some seed is left to run). -> the seeds' summaries."""
    todo, done = seeds_to_run(exp)
    if todo:
        done += _execute_group(todo, make(len(todo)))
    return done


def _execute_group(exps: list[Experiment], search: Search) -> list[dict]:
    S = len(exps)
    modes = []
    for e in exps:
        folder, mode = prepare(e)
        if mode == "fresh" and folder.exists():
            shutil.rmtree(folder)  # overwrite=true, or leftovers of a run that never checkpointed
        folder.mkdir(parents=True, exist_ok=True)
        modes.append((folder, mode))

    state = search.init()
    keys = seed_keys(exps[0].run.seed if S == 1 else [e.run.seed for e in exps])

    starts, rows = [], []
    for i, (e, (folder, mode)) in enumerate(zip(exps, modes)):
        one_like = state if S == 1 else jax.tree.map(lambda x: x[0], state)
        if mode == "resume":
            st, start = load_checkpoint(folder, one_like)
            r = [row for row in read_metrics(folder) if row["iteration"] < start]
            print(f"[{_name(e)}] resuming at iteration {start}", file=sys.stderr)
        else:
            st, start, r = one_like, 0, []
            atomic_write(folder / "config.yaml", yaml.safe_dump(e.to_dict(), sort_keys=False).encode())
        atomic_write(folder / "metrics.jsonl", "".join(json.dumps(x) + "\n" for x in r).encode())
        starts.append(start)
        rows.append(r)
        if S > 1:
            state = jax.tree.map(lambda a, b: a.at[i].set(b), state, st)
        else:
            state = st
    if len(set(starts)) > 1:
        where = ", ".join(f"seed{e.run.seed} at {s}" for e, s in zip(exps, starts))
        raise ConfigError("n_seeds", S, f"the seeds' checkpoints disagree ({where}): resume them with n_seeds=1")
    start = starts[0]
    run = exps[0].run
    state = search.place(state)

    # Compile: the rollout phase's programs by a first call (its result discarded: it costs one
    # batch, and keeps every iteration's timing free of compilation), the update ahead of time.
    t0 = time.perf_counter()
    W, ro, _, _ = jax.block_until_ready(search.rollout_phase(state, iteration_keys(keys, start), start))
    update_c = jax.jit(search.update_phase).lower(state, W, ro).compile()
    compile_s = time.perf_counter() - t0

    progress = Progress(_name(exps[0]) + (f"+{S - 1} seeds" if S > 1 else ""), run.iterations, run.progress)
    run_t0 = time.perf_counter()
    logs = [open(folder / "metrics.jsonl", "a") for folder, _ in modes]
    try:
        for i in range(start, run.iterations):
            k = iteration_keys(keys, i)
            ta = time.perf_counter()
            W, ro, state, evaluation = jax.block_until_ready(search.rollout_phase(state, k, i))
            tb = time.perf_counter()
            state, metrics = jax.block_until_ready(update_c(state, W, ro))
            tc = time.perf_counter()
            metrics = metrics | evaluation
            timing = {"t_rollout_ms": 1e3 * (tb - ta), "t_update_ms": 1e3 * (tc - tb), "t_iter_ms": 1e3 * (tc - ta)}
            for s, (e, log, m) in enumerate(zip(exps, logs, _to_python_seeds(metrics, S))):
                st = state if S == 1 else jax.tree.map(lambda x: x[s], state)
                row = {"iteration": i, "rollouts": (i + 1) * run.batch} | m
                if row["n_diverged"] == run.batch:
                    raise RunError(
                        f"[{_name(e)}] all {run.batch} rollouts diverged (non-finite state) at iteration {i}: "
                        "check the task's gains and initial weights; the last checkpoint is kept"
                    )
                _check_finite(row, i)
                if not all(np.all(np.isfinite(np.asarray(x))) for x in jax.tree.leaves(st.promp)):
                    raise RunError(
                        f"[{_name(e)}] the search distribution of {e.method} became non-finite at iteration {i}; "
                        "the last checkpoint is kept"
                    )
                row |= timing
                log.write(json.dumps(row) + "\n")
                log.flush()
                rows[s].append(row)
                if (i + 1) % run.checkpoint_every == 0 or i + 1 == run.iterations:
                    save_checkpoint(modes[s][0], st, i + 1)
            progress.update(i, rows[0][-1])
    finally:
        for log in logs:
            log.close()

    wall = time.perf_counter() - run_t0
    # The last update's mean: one more rollout phase (its samples unused) reuses the compiled
    # programs, where evaluate_phase alone (other shapes) would compile the simulation again.
    final = _to_python_seeds(search.rollout_phase(state, iteration_keys(keys, run.iterations), run.iterations)[3], S)
    summaries = []
    for s, (e, (folder, _), r) in enumerate(zip(exps, modes, rows)):
        summary = _summary(e, r[-1], compile_s, wall) | {"n_seeds_together": S, "final_distribution": final[s]}
        atomic_write(folder / "summary.json", (json.dumps(summary, indent=1) + "\n").encode())
        summaries.append(summary)
    return summaries
