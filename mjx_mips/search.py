"""One policy-search iteration: sample K weights, roll them out, score, update.

The iteration is split into two pure phases, so a run can time each of them, and fused into
one function for benchmarks and for `lax.scan` / vmap use. Every phase comes compiled from
here: call them as they are (a caller's jax.jit around them is allowed, never needed).

    rollout_phase(state, key, i) -> Sampled(W [K, M], rollout, state, evaluation)   sample + physics + rewards
    update_phase(state, W, ro)   -> Updated(state, metrics)                          MI, then the method's tell
    iteration(state, key, i)     -> Updated(state, metrics | evaluation)             both
    evaluate_phase(state, i)     -> evaluation                                       the mean trajectory alone

i is the iteration (a Python int, default 0): it picks the task in effect then,
`task.at_iteration(i)`, which is the task itself except for tasks that change during a search.

`evaluation` is the reward and success of the mean trajectory of the distribution the batch was
sampled from (mean_traj_reward, mean_traj_success). The rollout phase simulates it as one more
row of the batch (one more per device when sharded), so an iteration is one simulation call;
`evaluate_phase` simulates it alone, for the final distribution of a run.

`rollout_phase` runs as a few compiled programs of which the simulation is shared by every task
and method on the same model and batch size (see rollout.make_rollout), so a sweep compiles the
physics once per arm. Every other program of a search is shared too, within a process, with the
searches made before it that need the same one (`shared`): the rollout's programs by task
variant, chunk size, sharding and physics, the sampling by what the method's ask depends on
(`Method.ask_key`: K and M alone for the default ask, so methods that sample alike share it), the
split of the simulated rows by seeds and K, the update phase by the method's configuration, fit
target, MI estimator and seeds. So the command lines of a study (mjx_mips.commands.mi_study runs
them in one process) or the jobs of a multirun on one task, K and seed count compile the
rollout and the sampling once, and each method configuration's update once. `update_phase` is one program, jitted (not compiled ahead of time: a task
whose targets change during the search changes its shapes). The fused `iteration` is plain
Python over the two; under `mjx_mips.backend.jit` (the CPU needs its compiler options wherever
MJX is inside) it becomes one program that can go under `lax.scan`.
Iteration i draws its randomness from fold_in(key, i): a run resumed from a checkpoint at
iteration i continues with exactly the keys an uninterrupted run would have used.

The MI profile of every batch, MI(y_t; R) per timestep, is measured here once with the run's
`MISettings`: it is a metric of every method and the input of the MI-weighted ones (Batch.mi_t).
"""
from __future__ import annotations

import collections
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from mjx_mips.backend import model_fingerprint
from mjx_mips.episodic import make_evaluate
from mjx_mips.masking import masked_mean
from mjx_mips.methods import Batch, Method, SearchState
from mjx_mips.mi import MISettings
from mjx_mips.numerics import at_precision
from mjx_mips.rollout import Rollout, checked_model
from mjx_mips.task import TaskSpec

FIT_TARGETS = ("desired", "executed")


class Sampled(NamedTuple):
    """What the rollout phase returns. W [K, M] (or [S, K, M]): the sampled weights; rollout: their
    Rollout; state: the search state after the method's ask; evaluation: the mean trajectory's
    metrics (mean_traj_reward, mean_traj_success), of the distribution the batch was sampled from."""

    W: Array
    rollout: Rollout
    state: SearchState
    evaluation: dict


class Updated(NamedTuple):
    """What the update phase (and the fused iteration) returns: the new state and the metrics."""

    state: SearchState
    metrics: dict


class Search(NamedTuple):
    """The phases of one search (see the module docstring); `place` commits a state (e.g. a
    restored one) to the device(s) the phases run on."""

    method: Method
    init: Callable[[], SearchState]
    rollout_phase: Callable
    update_phase: Callable
    evaluate_phase: Callable
    iteration: Callable
    place: Callable[[SearchState], SearchState]


def iteration_key(key: Array, iteration: int | Array) -> Array:
    """The key of iteration i: independent of how the run got there."""
    return jax.random.fold_in(key, iteration)


def distribution_metrics(state: SearchState) -> dict:
    """Spread of the search distribution: trace and log-determinant of Sigma_w."""
    Sigma_w = state.promp.Sigma_w
    _, logdet = jnp.linalg.slogdet(Sigma_w)
    return {"sigma_trace": jnp.trace(Sigma_w), "sigma_logdet": logdet}


def sample_metrics(ro: Rollout, valid: Array, mi_t: Array) -> dict:
    """Per-batch statistics of the samples (valid ones only) and a summary of the MI profile mi_t [T]."""
    T = mi_t.shape[0]
    return {
        "mean_reward": masked_mean(ro.returns, valid),
        "best_reward": jnp.max(jnp.where(valid, ro.returns, -jnp.inf)),
        "success_rate": masked_mean(ro.success.astype(jnp.float32), valid),
        "n_diverged": jnp.sum(~valid),
        "mi_max": jnp.max(mi_t),
        "mi_mean": jnp.mean(mi_t),
        "mi_argmax_phase": jnp.argmax(mi_t) / (T - 1),
    }


def batch_of(ro: Rollout, W: Array, fit_to: str, mi: MISettings, null: bool = False) -> Batch:
    """What a method sees of K rollouts: the fitted trajectories and rewards with invalid samples
    zeroed (non-finite entries must not reach any arithmetic: 0 * NaN = NaN), the MI profile, and
    (null=True) its null profile."""
    valid = ro.finite
    Y = ro.q_des if fit_to == "desired" else ro.q_joints
    Y = jnp.where(valid[:, None, None], Y, 0.0)
    rewards = jnp.where(valid[:, None], ro.rewards, 0.0)
    returns = jnp.where(valid, ro.returns, 0.0)
    floor = mi.independence_level(Y.shape[0], Y.shape[2])
    mi_null = mi.null(Y, returns, mask=valid) if null else None
    return Batch(W, Y, rewards, returns, valid, mi.profile(Y, returns, mask=valid), floor, mi_null)


def batch_sharding(batch: int, devices=None) -> NamedSharding | None:
    """Sharding of the K samples over every device (a 1-D mesh, axis "k"); None on one device.

    Raises ValueError when K does not split evenly: uneven shards would make some devices
    simulate padding, and padding rows would have to be kept out of every reduction.
    """
    devices = jax.devices() if devices is None else devices
    n = len(devices)
    if n == 1:
        return None
    if batch % n:
        raise ValueError(f"batch={batch} does not split over the {n} devices: use a multiple of {n}")
    return NamedSharding(Mesh(np.asarray(devices), ("k",)), PartitionSpec("k"))


PROGRAMS_KEPT = 64  # programs `shared` keeps for later searches (the least recently used go first)
_PROGRAMS: "collections.OrderedDict[tuple, object]" = collections.OrderedDict()


def shared(key: tuple, build: Callable):
    """The program an earlier search of this process made for `key` (what it depends on, beside
    its inputs' shapes, which its jit tells apart), else build()'s, kept for the next search. A
    key that cannot be hashed (a user's task object that is not) gets build()'s, unshared."""
    try:
        program = _PROGRAMS.pop(key)
    except KeyError:
        program = build()
    except TypeError:
        return build()
    _PROGRAMS[key] = program
    while len(_PROGRAMS) > PROGRAMS_KEPT:
        _PROGRAMS.popitem(last=False)
    return program


def make_search(
    task: TaskSpec,
    method: Method,
    mi: MISettings = MISettings(),
    fit_to: str = "desired",
    chunk_size: int | None = None,
    shard: bool = False,
    n_seeds: int = 1,
    physics: str = "jax",
) -> Search:
    """Build the phases of policy search with `method` (its batch is K) on `task`.

    mi: the MI estimator of every batch's profile. fit_to: which trajectories the EM methods fit
    and the MI is measured on: "desired" (the commanded ProMP trajectories, the policy's own
    variables) or "executed" (the simulated positions of the controlled joints).
    chunk_size: simulate at most this many worlds at a time (bounds memory).
    shard: split the rollouts over every visible device (jax.devices(), all hosts after
    jax.distributed.initialize()). Only the samples are placed; XLA's partitioner carries the
    split through the vmapped simulation and turns the MI, REPS and EM sums over K into exact
    cross-device reductions, so results agree with one device to float32 rounding.
    n_seeds: S > 1 runs S independent searches as one program (purejaxrl-style): every phase
    takes and returns states and keys with a leading axis S, init() gives S identical states,
    the method's ask / tell are vmapped over seeds, and the S * K rollouts and the S mean
    trajectories are simulated in one call. Metrics come back as [S] arrays.
    physics: the simulation, "jax" (MJX's JAX implementation) or "warp" (MuJoCo Warp, one device:
    not with shard); see mjx_mips.rollout.
    """
    if fit_to not in FIT_TARGETS:
        raise ValueError(f"fit_to={fit_to!r}: choose one of {', '.join(FIT_TARGETS)}")
    if n_seeds < 1:
        raise ValueError(f"n_seeds={n_seeds}: must be >= 1")
    mi.bins(method.batch)  # a ConfigError now rather than at the first trace
    promp0 = task.init_promp()
    K, S = method.batch, n_seeds
    sharding = batch_sharding(S * K) if shard else None
    n_dev = 1 if sharding is None else sharding.mesh.size
    over_seeds = (lambda f: f) if S == 1 else jax.vmap

    def evaluator(i: int):
        """The episodic interface (mjx_mips.episodic), that any user-written optimizer uses too,
        of the task in effect at iteration i (made once per variant and model, physics shared).
        Its model is loaded and checked each time (`checked_model`), so an edited MJCF or a
        missing package is seen, not a rollout an earlier search built."""
        variant = task.at_iteration(i)
        if variant not in models:
            m, _ = checked_model(variant, physics)
            models[variant] = None if m is None else model_fingerprint(m)
        return shared(("evaluate", variant, models[variant], chunk_size, sharding, physics),
                      lambda: make_evaluate(variant, chunk_size=chunk_size, sharding=sharding, physics=physics))

    models = {}  # the fingerprint of each variant's model, checked once per search

    def rollout(rows: Array, i: int) -> Rollout:
        """The rows' episodes on the task in effect at iteration i."""
        return evaluator(i)(rows)[1]

    evaluator(0)  # checks the MJCF now

    def make_sample():
        @jax.jit
        @at_precision("update")  # the method's ask: sampling from its distribution
        def sample(state: SearchState, key: Array):
            """-> (W [K, M] or [S, K, M], the rows to simulate [S * K + P, M], state). The rows are the
            samples, then the S means of the sampled distributions (before ask) repeated to P, a
            multiple of the device count, so that they split evenly over the devices."""
            means = state.promp.mu_w.reshape(S, -1)
            W, state = over_seeds(method.ask)(key, state)
            pad = -(-S // n_dev) * n_dev
            rows = jnp.concatenate([W.reshape(S * K, -1), jnp.resize(means, (pad, means.shape[1]))])
            if sharding is not None:
                rows = jax.lax.with_sharding_constraint(rows, sharding)
            return W, rows, state

        return sample

    def make_split():
        @jax.jit
        def split(ro: Rollout) -> tuple[Rollout, dict]:
            """The simulated rows -> (the samples' Rollout, [K] or [S, K] leaves; the means' evaluation)."""
            samples = jax.tree.map(lambda x: x[: S * K].reshape((S, K) + x.shape[1:]) if S > 1 else x[:K], ro)
            return samples, evaluation(jax.tree.map(lambda x: x[S * K : S * K + S], ro))

        return split

    def evaluation(ro: Rollout) -> dict:
        """The mean trajectories' metrics, [S] (scalars for one seed)."""
        squeeze = (lambda x: x[0]) if S == 1 else (lambda x: x)
        return {"mean_traj_reward": squeeze(ro.returns), "mean_traj_success": squeeze(ro.success.astype(jnp.float32))}

    sample = shared(("sample", method.ask_key, S, n_dev, sharding), make_sample)
    split = shared(("split", S, K), make_split)

    def rollout_phase(state: SearchState, key: Array, i: int = 0) -> Sampled:
        W, rows, state = sample(state, key)
        ro, ev = split(rollout(rows, i))
        return Sampled(W, ro, state, ev)

    def update_one(state: SearchState, W: Array, ro: Rollout) -> Updated:
        batch = batch_of(ro, W, fit_to, mi, method.needs_null)
        state, info = method.tell(state, batch)
        metrics = sample_metrics(ro, batch.valid, batch.mi_t) | distribution_metrics(state) | info
        return Updated(state, metrics)

    def evaluate_phase(state: SearchState, i: int = 0) -> dict:
        return evaluation(rollout(state.promp.mu_w.reshape(S, -1), i))

    def iteration(state: SearchState, key: Array, i: int = 0) -> Updated:
        sampled = rollout_phase(state, key, i)
        state, metrics = update_phase(sampled.state, sampled.W, sampled.rollout)
        return Updated(state, metrics | sampled.evaluation)

    def place(state: SearchState) -> SearchState:
        # Committed like the phases' outputs, so that the first iteration's inputs have the same
        # placement as every later one's and nothing compiles twice.
        where = jax.devices()[0] if sharding is None else NamedSharding(sharding.mesh, PartitionSpec())
        return jax.device_put(state, where)

    def init() -> SearchState:
        state = method.init(promp0)
        state = state if S == 1 else jax.tree.map(lambda x: jnp.broadcast_to(x, (S,) + jnp.shape(x)), state)
        return place(state)

    update_phase = shared(("update", method, fit_to, mi, S), lambda: jax.jit(at_precision("update")(over_seeds(update_one))))
    return Search(method, init, rollout_phase, update_phase, evaluate_phase, iteration, place)


def seed_of(tree, s: int, n_seeds: int):
    """Seed s of a pytree laid out as the phases lay out S = n_seeds seeds (a leading seed axis;
    the tree itself for one seed)."""
    return tree if n_seeds == 1 else jax.tree.map(lambda x: x[s], tree)


def seed_keys(seeds) -> Array:
    """The base key of each seed. seeds: an int, or a sequence of S ints -> key, or keys [S, 2]."""
    if isinstance(seeds, int):
        return jax.random.PRNGKey(seeds)
    return jnp.stack([jax.random.PRNGKey(s) for s in seeds])


def iteration_keys(keys: Array, iteration: int | Array) -> Array:
    """iteration_key of one base key [2] or of each of S keys [S, 2]."""
    if keys.ndim == 1:
        return iteration_key(keys, iteration)
    return jax.vmap(iteration_key, in_axes=(0, None))(keys, iteration)
