"""Run policy search to completion: compile, iterate, log, checkpoint, resume. The runner loops;
the store (`RunFolder`) writes every file.

Rerunning the same command resumes from the checkpoint; because iteration i always uses the key
fold_in(PRNGKey(seed), i), the resumed run's metrics equal an uninterrupted run's (bitwise on the
CPU). Finished runs are skipped unless overwrite=true.

With n_seeds = S > 1 the S seeds run as one program (`make_search(..., n_seeds=S)`): one
compilation, one simulation call per phase for all seeds, and still one folder per seed, each
written as if its seed had run alone (the phase timings are the group's).
"""
from __future__ import annotations

import math
import sys
import time
from typing import Callable

import jax
import numpy as np

from mjx_mips import backend
from mjx_mips.experiment import interrupts, timeline
from mjx_mips.experiment.config import Experiment
from mjx_mips.experiment.sinks import open_sink
from mjx_mips.experiment.store import Damaged, RunError, RunFolder, differences
from mjx_mips.experiment.train import compile_phases, final_evaluation, steps
from mjx_mips.search import Search, seed_keys, seed_of
from mjx_mips.validation import ConfigError

__all__ = ["RunError", "execute", "check_folders"]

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


def _check_finite(row: dict, iteration: int) -> None:
    for k, v in row.items():
        if isinstance(v, float) and not math.isfinite(v):
            raise RunError(f"metric {k} is {v} at iteration {iteration}: refusing to log a non-finite number")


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


def _summary(folder: RunFolder, last: dict, compile_s: float, wall_s: float) -> dict:
    c = folder.config
    return {
        "task": c["task"],
        "method": c["method"]["name"],
        "label": c["label"],
        "seed": c["seed"],
        "batch": c["batch"],
        "iterations": c["iterations"],
        "device": jax.devices()[0].device_kind,
        "backend": jax.default_backend(),
        "versions": backend.versions(),
        "compile_s": compile_s,  # includes one rollout phase's run
        "wall_s_this_session": wall_s,
        "final": {k: v for k, v in last.items() if k not in TIMING_KEYS and k != "run_id"},
        "date": time.strftime("%Y-%m-%d"),
    }


def _split_finished(folders: list[RunFolder], quiet: bool = False) -> tuple[list[RunFolder], list[dict]]:
    """The folders whose runs are not finished yet, and the summaries of those that are.
    Raises ConfigError (a folder of another configuration) or Damaged."""
    todo, done = [], []
    for folder in folders:
        if folder.mode() == "skip":
            if not quiet:
                print(f"[{folder.name}] finished already: {folder.path} (overwrite=true redoes it)", file=sys.stderr)
            done.append(folder.summary())
        else:
            todo.append(folder)
    return todo, done


def check_folders(exps: list[Experiment]) -> None:
    """Before a (multi)run starts: no two jobs write one folder with different configurations,
    no folder is being written right now (Busy), holds a run of another configuration
    (ConfigError) or is damaged (Damaged)."""
    seen: dict = {}
    for exp in exps:
        for one in exp.seeds():
            folder = RunFolder(one)
            other = seen.setdefault(folder.path, folder)
            if other.identity != folder.identity:
                raise ConfigError("label", one.label, f"two jobs of this command write {folder.path} with different "
                                  f"settings ({', '.join(differences(other.identity, folder.identity))}); give them labels, "
                                  "e.g. 'label=name-${method.epsilon}'")
            folder.check_free()
            folder.mode()


def execute(exp: Experiment, make: Callable[[int], Search]) -> list[dict]:
    """Run (or resume, or skip) every seed of exp. make(n_seeds) -> the Search for that many
    seeds (built only if some seed is left to run). -> the seeds' summaries."""
    todo, done = _split_finished([RunFolder(one) for one in exp.seeds()])
    locked = []
    try:
        for folder in todo:
            folder.acquire()
            locked.append(folder)
        todo, more = _split_finished(locked, quiet=True)  # again, under the locks: another run may have finished meanwhile
        done += more
        if todo:
            done += _execute_group(todo, make(len(todo)))
    finally:
        for folder in locked:
            folder.release()
    return done


def _start(folders: list[RunFolder], search: Search):
    """Each seed's starting point: its checkpoint (resumed) or the initial state (fresh), stacked
    into the group's state. -> (state, start iteration, each seed's metrics rows so far). Raises
    Damaged when the seeds' checkpoints are at different iterations."""
    S = len(folders)
    state = search.init()
    one_like = state if S == 1 else jax.tree.map(lambda x: x[0], state)
    starts, rows = [], []
    for i, f in enumerate(folders):
        st, start, r = f.begin(one_like)
        if st is not None:
            print(f"[{f.name}] resuming at iteration {start}", file=sys.stderr)
            state = st if S == 1 else jax.tree.map(lambda a, b: a.at[i].set(b), state, st)
        starts.append(start)
        rows.append(r)
    if len(set(starts)) > 1:
        at = ", ".join(f"seed{f.exp.run.seed} at {s}" for f, s in zip(folders, starts))
        raise Damaged(f"the seeds' checkpoints are at different iterations ({at}): resume them with n_seeds=1")
    return search.place(state), starts[0], rows


def _check_row(folder: RunFolder, row: dict, promp, i: int) -> None:
    """A metrics row and the distribution after iteration i are fit to keep. Raises RunError."""
    exp = folder.exp
    if row["n_diverged"] == exp.run.batch:
        raise RunError(f"[{folder.name}] all {exp.run.batch} rollouts diverged (non-finite state) at iteration {i}: "
                       "check the task's gains and initial weights; the last checkpoint is kept")
    _check_finite(row, i)
    if not all(np.all(np.isfinite(x)) for x in jax.tree.leaves(promp)):
        raise RunError(f"[{folder.name}] the search distribution of {exp.method} became non-finite at iteration {i}; "
                       "the last checkpoint is kept")


def _iterate(folders: list[RunFolder], search: Search, keys, state, start: int, rows: list[list[dict]], progress):
    """Iterations start .. end of the group: compile, then per iteration (`train.steps`) one
    transfer to the host, each seed's row checked and appended, its checkpoint saved.
    -> (the last state, compile seconds, the loop's start time, {seed index: RunError} of the
    seeds that failed).

    A seed whose row or distribution is not fit to keep (`_check_row`) ends alone: its line is
    printed, nothing more is written to its folder (its last checkpoint stays, to resume from or to
    read), and the others go on. The seeds of a program are independent (every phase is vmapped
    over them), so they finish bitwise as they would have without it; the failed seed's slot is
    reset to its last good state, so that the program goes on computing finite numbers there
    (which nothing reads) rather than non-finite ones, which can slow a simulation down."""
    S, run = len(folders), folders[0].exp.run
    timeline.mark("compile")
    compile_s = compile_phases(search, state, keys, start)
    timeline.mark("iterate")
    sinks = [open_sink(run.log, f.path, r) for f, r in zip(folders, rows)]  # log=: rows besides metrics.jsonl
    failed: dict[int, RunError] = {}
    run_t0 = time.perf_counter()
    interrupts.check()  # a Ctrl-C whose KeyboardInterrupt was dropped (raised in a gc callback) stops here
    i = start
    while i < run.iterations:
        before = state
        for step in steps(search, state, keys, i, run.iterations):
            i, state = step.iteration, step.state
            timing = {"t_rollout_ms": 1e3 * step.rollout_s, "t_update_ms": 1e3 * step.update_s,
                      "t_iter_ms": 1e3 * (step.rollout_s + step.update_s)}
            checkpoint = (i + 1) % run.checkpoint_every == 0 or i + 1 == run.iterations
            # One transfer of everything the host needs this iteration, sliced per seed in NumPy:
            # a device slice per seed and leaf costs ~0.2 ms on the CPU, and the GPU sweep spent
            # ~45 ms an iteration outside the two phases when it sliced that way.
            host_metrics, host_state = jax.device_get((step.metrics, state if checkpoint else state.promp))
            host_promp = host_state.promp if checkpoint else host_state
            newly = []
            for s, (f, m) in enumerate(zip(folders, _to_python_seeds(host_metrics, S))):
                if s in failed:
                    continue
                row = {"iteration": i, "rollouts": (i + 1) * run.batch} | m
                try:
                    _check_row(f, row, seed_of(host_promp, s, S), i)
                except RunError as e:
                    if S == 1:
                        raise
                    failed[s] = e
                    newly.append(s)
                    print(f"error: {e} (this seed stopped; the other seeds go on)", file=sys.stderr)
                    continue
                rows[s].append(f.append(row | timing))
                if checkpoint:
                    f.checkpoint(seed_of(host_state, s, S), i + 1)
                sinks[s](rows[s][-1], checkpoint)
            alive = [s for s in range(S) if s not in failed]
            if not alive:
                raise RunError(f"[{folders[0].name} +{S - 1} seeds] every seed failed: "
                               + "; ".join(str(failed[s]) for s in sorted(failed)))
            progress.update(rows[alive[0]][-1])
            interrupts.check()  # ... and here, before the next iteration is computed
            i += 1
            if newly:  # the failed seeds back to their last good state: restart the loop from there
                state = _reset_seeds(state, before, newly)
                break
            before = state
    timeline.mark("iterated")
    for sink in sinks:
        sink.close()
    return state, compile_s, run_t0, failed


def _reset_seeds(state, good, seeds: list[int]):
    """state with the slots `seeds` of its leading seed axis taken from `good`."""
    index = np.asarray(seeds)
    return jax.tree.map(lambda x, g: x.at[index].set(g[index]), state, good)


def _execute_group(folders: list[RunFolder], search: Search) -> list[dict]:
    """Run the seeds of `folders` (locked) as one program, from where they stand to the end."""
    exps = [f.exp for f in folders]
    S, run = len(exps), exps[0].run
    keys = seed_keys(exps[0].run.seed if S == 1 else [e.run.seed for e in exps])
    try:
        state, start, rows = _start(folders, search)
        progress = Progress(folders[0].name + (f" +{S - 1} seeds" if S > 1 else ""), start, run.iterations, run.progress)
        try:
            state, compile_s, run_t0, failed = _iterate(folders, search, keys, state, start, rows, progress)
        finally:
            progress.close()
    finally:
        for f in folders:
            f.close()  # a fresh run without a checkpoint leaves nothing

    wall = time.perf_counter() - run_t0
    final = _to_python_seeds(final_evaluation(search, state, keys, run.iterations), S)
    summaries = []
    for s, (f, r) in enumerate(zip(folders, rows)):
        if s in failed:
            continue
        summary = _summary(f, r[-1], compile_s, wall) | {"n_seeds_together": S, "final_distribution": final[s]}
        f.finish(summary)
        summaries.append(summary)
        print(f"[{f.name}] done: {run.iterations} iterations, mean trajectory reward "
              f"{final[s]['mean_traj_reward']:.4g}, success {final[s]['mean_traj_success']:.0f}; results in {f.path}",
              file=sys.stderr)
    timeline.mark("written")
    if failed:
        names = ", ".join(folders[s].name.rsplit("/", 1)[-1] for s in sorted(failed))
        raise RunError(f"[{folders[0].name.rsplit('/', 1)[0]}] {len(failed)} of {S} seeds failed ({names}; each said why "
                       f"above, its last checkpoint kept); the other {S - len(failed)} finished")
    return summaries
