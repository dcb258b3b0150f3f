"""A whole policy search from Python, writing nothing: `train` runs one and returns its final state
and per-iteration metrics (as brax's `train` and purejaxrl's `make_train` do); `steps` is the loop
itself, one `Step` per iteration, for callers that record, render or stop between iterations.

    from mjx_mips import train
    result = train("viapoint", "mi_em", iterations=40, batch=256, params={"epsilon": 0.5})
    result.promp.mu_w                      # the learned distribution's mean weights [M]
    result.metrics["mean_traj_reward"]     # [iterations] ([iterations, S] with n_seeds=S)
    result.final["mean_traj_success"]      # the learned distribution's mean trajectory

The command line runs the same loop (`runner` writes run folders from `steps`): the same settings
give the same numbers as `python sweeps/run.py` with them (bitwise on the CPU). Settings are
checked as the command line checks them, one line naming a bad value (ConfigError; NumPy's scalars
are numbers as Python's are), and a search that fails where the command line's run fails (every
rollout diverged, a metric or the distribution not finite: its exit status 3) raises SearchFailed,
one line naming each failed seed.

The one home of "the method and the search of an Experiment" (`method_of`, `search_of`): the
runner, `results.load_run`, render, switch timing and the studies build them here.
"""
from __future__ import annotations

import time
from typing import Any, Iterator, Mapping, NamedTuple

import jax
import numpy as np

from mjx_mips.experiment.config import Experiment, experiment_from_config
from mjx_mips.experiment.store import RunError
from mjx_mips.validation import ConfigError

# Run settings about run folders and the terminal: a search from Python has none of them.
_FOLDER_SETTINGS = ("out", "label", "overwrite", "checkpoint_every", "keep_checkpoints", "progress", "log", "debug")


class Step(NamedTuple):
    """One iteration done. iteration: its index i (0-based); state: the search state after it;
    metrics: the update's metrics and the evaluation of the distribution the batch was sampled
    from (device arrays: scalars, or [S] with n_seeds = S); rollout_s, update_s: each phase's
    wall time (each phase is waited for)."""

    iteration: int
    state: Any
    metrics: dict
    rollout_s: float
    update_s: float


class Trained(NamedTuple):
    """What `train` returns. experiment: the checked settings; state: the final search state;
    metrics: name -> [iterations] array ([iterations, S] with n_seeds = S), one entry per
    iteration as metrics.jsonl's rows; final: the mean trajectory of the final distribution
    (mean_traj_reward, mean_traj_success: scalars, or [S])."""

    experiment: Experiment
    state: Any
    metrics: dict
    final: dict

    @property
    def promp(self):
        """The learned search distribution (ProMP; leaves with a leading seed axis for n_seeds > 1)."""
        return self.state.promp


def experiment(task: str, method: str = "mi_em", *, params: dict | None = None, mi: dict | None = None,
               **run) -> Experiment:
    """The checked Experiment of a search from Python: task and method by name, the method's
    settings (params, e.g. {"epsilon": 0.5}), the MI estimator's (mi) and the run settings
    (iterations, batch, seed, n_seeds, fit_to, chunk, shard, physics). Raises ConfigError naming a bad or
    unknown value."""
    for key in run:
        if key in _FOLDER_SETTINGS:
            raise ConfigError(key, run[key], "train writes no run folder: use `python sweeps/run.py` for that")
    for name, given, example in (("params", params, "{'epsilon': 0.5}"), ("mi", mi, "{'n_bins': 8}")):
        if given is not None and not isinstance(given, Mapping):
            raise ConfigError(name, given, f"must be a mapping of setting names to values, e.g. {example}")
    return experiment_from_config({"task": task, **run, "mi": dict(mi or {}), "method": dict(params or {})}, method)


def method_of(exp: Experiment, task):
    """The method of exp, for its batch and the task's weights."""
    from mjx_mips.methods import get_method

    return get_method(exp.method)(exp.params, exp.run.batch, task.n_weights)


def search_of(exp: Experiment, task, n_seeds: int | None = None, shard: bool | None = None):
    """The Search of exp on task (`search.make_search` with exp's settings); n_seeds and shard
    default to exp's."""
    from mjx_mips.search import make_search

    return make_search(task, method_of(exp, task), exp.mi, exp.run.fit_to, exp.run.chunk,
                       exp.run.shard if shard is None else shard, exp.run.n_seeds if n_seeds is None else n_seeds,
                       physics=exp.run.physics)


def seed_keys_of(exp: Experiment, n_seeds: int | None = None):
    """The base keys of exp's seeds seed .. seed + n_seeds - 1 as the phases take them (one key
    for one seed, [S, 2] for S); n_seeds defaults to exp's."""
    from mjx_mips.search import seed_keys

    S = exp.run.n_seeds if n_seeds is None else n_seeds
    return seed_keys(exp.run.seed if S == 1 else list(range(exp.run.seed, exp.run.seed + S)))


def compile_phases(search, state, keys, start: int = 0) -> float:
    """Compile both phases by a first call of each at iteration `start` (results discarded: it
    costs one batch and keeps every iteration's timing free of compilation). -> seconds.

    One phase after the other, in this thread. Compiling the update phase in a second thread
    beside the rollout phase (on stand-ins of the rollout's shapes) was tried and taken out: on 2
    shared CPU cores it gained nothing (viapoint, K = 256: compile 11.1-31.3 s with the thread,
    11.2-13.6 s without, 3 runs each) and the thread's tracing, which holds Python's lock, slowed
    the physics' tracing 1.4-5.5x; on an H200 the small programs compiled beside it took 4.5 s
    (`sample`) and 3.8 s (`prepare`) where they take tenths of a second alone
    (results/perf-notes.md, "Start-up")."""
    from mjx_mips.search import iteration_keys

    t0 = time.perf_counter()
    first = jax.block_until_ready(search.rollout_phase(state, iteration_keys(keys, start), start))
    jax.block_until_ready(search.update_phase(state, first.W, first.rollout))
    return time.perf_counter() - t0


def steps(search, state, keys, start: int, stop: int) -> Iterator[Step]:
    """Iterations start .. stop - 1 from `state`: iteration i samples with fold_in(keys, i), so a
    loop resumed at i continues as an uninterrupted one would. keys: `search.seed_keys` of the
    seed(s). Each iteration is computed when the caller asks for it."""
    from mjx_mips.search import iteration_keys

    for i in range(start, stop):
        ta = time.perf_counter()
        sampled = jax.block_until_ready(search.rollout_phase(state, iteration_keys(keys, i), i))
        tb = time.perf_counter()
        state, metrics = jax.block_until_ready(search.update_phase(sampled.state, sampled.W, sampled.rollout))
        tc = time.perf_counter()
        yield Step(i, state, metrics | sampled.evaluation, tb - ta, tc - tb)


def final_evaluation(search, state, keys, iterations: int) -> dict:
    """The mean trajectory of `state`'s distribution after `iterations` iterations (reward,
    success). One more rollout phase, its samples unused, reuses the compiled programs, where
    evaluate_phase alone (other shapes) would compile the simulation again."""
    from mjx_mips.search import iteration_keys

    return search.rollout_phase(state, iteration_keys(keys, iterations), iterations).evaluation


class SearchFailed(RunError):
    """A search of `train` failed where sweeps/run.py's run of it fails (its exit status 3): every
    rollout of a seed diverged, or a metric or the search distribution of a seed became
    non-finite. failed: {seed: (iteration, why)}; trained: the Trained of the iterations run (the
    other seeds of an n_seeds program ran on to the end, so their results are there; final
    evaluation {} where no seed did)."""

    def __init__(self, message: str, failed: dict[int, tuple[int, str]], trained: Trained):
        super().__init__(message)
        self.failed, self.trained = failed, trained


def failures(exp: Experiment, metrics: dict, promp) -> dict[int, str]:
    """{seed: why} of the seeds whose iteration the command line's runner refuses to keep (its
    row check): all rollouts diverged, a metric that is not finite, a search distribution that is
    not. metrics, promp: one iteration's, on the host (leading [S] axis with n_seeds = S > 1)."""
    S = exp.run.n_seeds
    per_seed = lambda x: np.asarray(x).reshape(S, -1)  # noqa: E731 - [S, ...] flattened, also for S = 1
    leaves = [per_seed(x) for x in jax.tree.leaves(promp)]
    out = {}
    for s in range(S):
        floats = {k: per_seed(v)[s] for k, v in metrics.items() if np.issubdtype(np.asarray(v).dtype, np.floating)}
        bad = next((k for k, v in floats.items() if not np.all(np.isfinite(v))), None)
        if int(per_seed(metrics["n_diverged"])[s, 0]) == exp.run.batch:
            out[exp.run.seed + s] = f"all {exp.run.batch} rollouts diverged (non-finite state)"
        elif bad is not None:
            out[exp.run.seed + s] = f"metric {bad} is {float(floats[bad].reshape(-1)[0])}"
        elif not all(np.all(np.isfinite(x[s])) for x in leaves):
            out[exp.run.seed + s] = f"the search distribution of {exp.method} became non-finite"
    return out


def train(task: str, method: str = "mi_em", *, params: dict | None = None, mi: dict | None = None, **run) -> Trained:
    """Run a whole search of `method` on `task` (see `experiment` for the settings; the run
    settings' defaults are the command line's). -> Trained. Raises ConfigError on bad settings,
    SearchFailed (a RunError, as sweeps/run.py exits 3) naming each seed whose search failed
    (`failures`), once every seed has failed or the others have run to the end."""
    from mjx_mips.tasks import get_task

    exp = experiment(task, method, params=params, mi=mi, **run)
    search = search_of(exp, get_task(exp.run.task))
    keys = seed_keys_of(exp)
    state = search.init()
    rows, failed = [], {}
    for step in steps(search, state, keys, 0, exp.run.iterations):
        state = step.state
        row, promp = jax.device_get((step.metrics, state.promp))
        rows.append(row)
        failed |= {seed: (step.iteration, why) for seed, why in failures(exp, row, promp).items() if seed not in failed}
        if len(failed) == exp.run.n_seeds:
            break  # nothing left to run
    metrics = {k: np.stack([np.asarray(r[k]) for r in rows]) for k in rows[0]}
    final = {}
    if len(failed) < exp.run.n_seeds:
        final = jax.device_get(final_evaluation(search, state, keys, exp.run.iterations))
    trained = Trained(exp, state, metrics, {k: np.asarray(v) for k, v in final.items()})
    if failed:
        said = "; ".join(f"seed {seed} at iteration {i}: {why}" for seed, (i, why) in sorted(failed.items()))
        rest = " (the other seeds ran to the end: SearchFailed.trained holds them)" if final else ""
        raise SearchFailed(f"{exp.run.task}/{exp.label}: the search failed, as sweeps/run.py's run fails (exit status 3): "
                           f"{said}{rest}", failed, trained)
    return trained
