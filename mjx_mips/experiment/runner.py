"""Run policy search to completion: compile, iterate, log, checkpoint, resume (files: store.py).

Rerunning the same command resumes from the checkpoint; because iteration i always uses the key
fold_in(PRNGKey(seed), i), the resumed run's metrics equal an uninterrupted run's (bitwise on the
CPU). Finished runs are skipped unless overwrite=true.

With n_seeds = S > 1 the S seeds run as one program (`make_search(..., n_seeds=S)`): one
compilation, one simulation call per phase for all seeds, and still one folder per seed, each
written as if its seed had run alone (the phase timings are the group's).
"""
from __future__ import annotations

import json
import math
import sys
import time
from typing import Callable

import jax
import numpy as np
import yaml

from mjx_mips import backend
from mjx_mips.experiment.store import (
    Damaged,
    RunError,
    RunFolder,
    atomic_write,
    load_checkpoint,
    read_metrics,
    save_checkpoint,
)
from mjx_mips.experiment.config import Experiment
from mjx_mips.search import Search, iteration_keys, seed_keys
from mjx_mips.validation import ConfigError

__all__ = ["RunError", "execute", "seeds_to_run", "check_folders"]

TIMING_KEYS = ("t_rollout_ms", "t_update_ms", "t_iter_ms")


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


def _seed_of(tree, s: int, n_seeds: int):
    """Seed s of a pytree of host arrays with a leading seed axis (the tree itself for one seed)."""
    return tree if n_seeds == 1 else jax.tree.map(lambda x: x[s], tree)


def _check_finite(row: dict, iteration: int) -> None:
    for k, v in row.items():
        if isinstance(v, float) and not math.isfinite(v):
            raise RunError(f"metric {k} is {v} at iteration {iteration}: refusing to log a non-finite number")


def name_of(exp: Experiment) -> str:
    return f"{exp.run.task}/{exp.label}/seed{exp.run.seed}"


class Progress:
    """A live progress bar on a terminal (rich): iteration, reward, success, time per iteration
    and time left. Silent when stderr is not a terminal or progress=false."""

    def __init__(self, name: str, start: int, total: int, enabled: bool):
        self.bar = None
        if enabled and sys.stderr.isatty():
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress as Bar, TextColumn, TimeRemainingColumn

            self.bar = Bar(TextColumn(f"[bold]{name}"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[info]}"),
                           TimeRemainingColumn(), console=Console(stderr=True), transient=True)
            self.task = self.bar.add_task(name, total=total, completed=start, info="compiling ...")
            self.bar.start()

    def update(self, row: dict) -> None:
        if self.bar is not None:
            info = (f"reward {row['mean_reward']:.3g}  mean-traj {row['mean_traj_reward']:.3g}  "
                    f"success {row['success_rate']:.2f}  {row['t_iter_ms']:.0f} ms/it")
            self.bar.update(self.task, advance=1, info=info)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()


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
    Raises ConfigError (a folder of another configuration) or Damaged."""
    todo, done = [], []
    for s in range(exp.run.seed, exp.run.seed + exp.run.n_seeds):
        one = exp.for_seed(s)
        folder = RunFolder(one)
        if folder.mode() == "skip":
            if not quiet:
                print(f"[{name_of(one)}] finished already: {folder.path} (overwrite=true redoes it)", file=sys.stderr)
            done.append(folder.summary())
        else:
            todo.append(one)
    return todo, done


def check_folders(exps: list[Experiment]) -> None:
    """Before a (multi)run starts: no two jobs write one folder with different configurations,
    no folder is being written right now (Busy), holds a run of another configuration
    (ConfigError) or is damaged (Damaged)."""
    seen: dict = {}
    for exp in exps:
        for s in range(exp.run.seed, exp.run.seed + exp.run.n_seeds):
            one = exp.for_seed(s)
            folder = RunFolder(one)
            other = seen.setdefault(folder.path, one)
            if other.identity() != one.identity():
                from mjx_mips.experiment.store import differences

                raise ConfigError("label", one.label, f"two jobs of this command write {folder.path} with different "
                                  f"settings ({', '.join(differences(other.identity(), one.identity()))}); give them labels, "
                                  "e.g. 'label=name-${method.epsilon}'")
            folder.check_free()
            folder.mode()


def execute(exp: Experiment, make: Callable[[int], Search]) -> list[dict]:
    """Run (or resume, or skip) every seed of exp. make(n_seeds) -> the Search for that many
    seeds (built only if some seed is left to run). -> the seeds' summaries."""
    todo, done = seeds_to_run(exp)
    if not todo:
        return done
    locked = []
    try:
        for e in todo:
            folder = RunFolder(e)
            folder.acquire()
            locked.append(folder)
        todo, more = seeds_to_run(exp, quiet=True)  # again, under the locks: another run may have finished meanwhile
        done += more
        folders = [f for f in locked if f.exp in todo]
        if folders:
            done += _execute_group(folders, make(len(folders)))
    finally:
        for f in locked:
            f.release()
    return done


def _execute_group(folders: list[RunFolder], search: Search) -> list[dict]:
    exps = [f.exp for f in folders]
    S = len(exps)
    state = search.init()
    keys = seed_keys(exps[0].run.seed if S == 1 else [e.run.seed for e in exps])
    one_like = state if S == 1 else jax.tree.map(lambda x: x[0], state)

    # Per seed: where it is written (the run folder, or the staging folder of a fresh run until
    # its first checkpoint), its state, the iteration it starts at and its metrics so far.
    where, starts, rows, fresh = [], [], [], []
    for i, f in enumerate(folders):
        if f.mode() == "resume":
            st, start = load_checkpoint(f.path, one_like, f.exp.identity())
            r = read_metrics(f.path, start)
            atomic_write(f.path / "metrics.jsonl", "".join(json.dumps(x) + "\n" for x in r).encode())
            print(f"[{name_of(f.exp)}] resuming at iteration {start}", file=sys.stderr)
            where.append(f.path)
            fresh.append(False)
        else:
            st, start, r = one_like, 0, []
            where.append(f.start_fresh())
            fresh.append(True)
        if S > 1:
            state = jax.tree.map(lambda a, b: a.at[i].set(b), state, st)
        else:
            state = st
        starts.append(start)
        rows.append(r)
    if len(set(starts)) > 1:
        at = ", ".join(f"seed{e.run.seed} at {s}" for e, s in zip(exps, starts))
        raise Damaged(f"the seeds' checkpoints are at different iterations ({at}): resume them with n_seeds=1")
    start = starts[0]
    run = exps[0].run
    state = search.place(state)

    # Compile by a first call of each phase (results discarded: it costs one batch and keeps every
    # iteration's timing free of compilation). The update is jitted, not compiled ahead of time: a
    # task whose targets change during the search (TaskSpec.at_iteration) changes its shapes.
    progress = Progress(name_of(exps[0]) + (f" +{S - 1} seeds" if S > 1 else ""), start, run.iterations, run.progress)
    try:
        t0 = time.perf_counter()
        W, ro, _, _ = jax.block_until_ready(search.rollout_phase(state, iteration_keys(keys, start), start))
        update_c = jax.jit(search.update_phase)
        jax.block_until_ready(update_c(state, W, ro))
        compile_s = time.perf_counter() - t0

        run_t0 = time.perf_counter()
        for i in range(start, run.iterations):
            ta = time.perf_counter()
            W, ro, state, evaluation = jax.block_until_ready(search.rollout_phase(state, iteration_keys(keys, i), i))
            tb = time.perf_counter()
            state, metrics = jax.block_until_ready(update_c(state, W, ro))
            tc = time.perf_counter()
            timing = {"t_rollout_ms": 1e3 * (tb - ta), "t_update_ms": 1e3 * (tc - tb), "t_iter_ms": 1e3 * (tc - ta)}
            checkpoint = (i + 1) % run.checkpoint_every == 0 or i + 1 == run.iterations
            # One transfer of everything the host needs this iteration, sliced per seed in NumPy:
            # a device slice per seed and leaf costs ~0.2 ms on the CPU, and the GPU sweep spent
            # ~45 ms an iteration outside the two phases when it sliced that way.
            host_metrics, host_state = jax.device_get((metrics | evaluation, state if checkpoint else state.promp))
            host_promp = host_state.promp if checkpoint else host_state
            for s, (f, m) in enumerate(zip(folders, _to_python_seeds(host_metrics, S))):
                row = {"iteration": i, "rollouts": (i + 1) * run.batch} | m
                if row["n_diverged"] == run.batch:
                    raise RunError(
                        f"[{name_of(f.exp)}] all {run.batch} rollouts diverged (non-finite state) at iteration {i}: "
                        "check the task's gains and initial weights; the last checkpoint is kept"
                    )
                _check_finite(row, i)
                if not all(np.all(np.isfinite(x)) for x in jax.tree.leaves(_seed_of(host_promp, s, S))):
                    raise RunError(
                        f"[{name_of(f.exp)}] the search distribution of {f.exp.method} became non-finite at iteration {i}; "
                        "the last checkpoint is kept"
                    )
                row |= timing
                with open(where[s] / "metrics.jsonl", "a") as log:
                    log.write(json.dumps(row) + "\n")
                rows[s].append(row)
                if checkpoint:
                    save_checkpoint(where[s], _seed_of(host_state, s, S), i + 1, f.exp.identity())
                    if fresh[s]:  # the first checkpoint: the run now has something to keep
                        atomic_write(where[s] / "config.yaml", yaml.safe_dump(f.exp.to_dict(), sort_keys=False).encode())
                        where[s], fresh[s] = f.promote(), False
            progress.update(rows[0][-1])
    finally:
        progress.close()
        for f, is_fresh in zip(folders, fresh):
            if is_fresh:
                f.discard_partial()

    wall = time.perf_counter() - run_t0
    # The last update's mean: one more rollout phase (its samples unused) reuses the compiled
    # programs, where evaluate_phase alone (other shapes) would compile the simulation again.
    final = _to_python_seeds(search.rollout_phase(state, iteration_keys(keys, run.iterations), run.iterations)[3], S)
    summaries = []
    for s, (f, r) in enumerate(zip(folders, rows)):
        summary = _summary(f.exp, r[-1], compile_s, wall) | {"n_seeds_together": S, "final_distribution": final[s]}
        atomic_write(f.path / "summary.json", (json.dumps(summary, indent=1) + "\n").encode())
        summaries.append(summary)
        print(f"[{name_of(f.exp)}] done: {run.iterations} iterations, mean trajectory reward "
              f"{final[s]['mean_traj_reward']:.4g}, success {final[s]['mean_traj_success']:.0f}; results in {f.path}",
              file=sys.stderr)
    return summaries
