"""One policy-search iteration: sample K weights, roll them out, score, update.

The iteration is split into three pure phases, so a run can time each of them, and fused into
one function for benchmarks and for `lax.scan` / vmap use:

    rollout_phase(state, key)  -> (W [K, M], Rollout, state)     sample + physics + rewards
    update_phase(state, W, ro) -> (state, metrics)               MI, then the method's tell
    evaluate_phase(state)      -> metrics                        the mean trajectory's rollout
    iteration(state, key)      -> (state, metrics)               all three

Compile them with `mjx_mips.backend.jit` (the CPU needs its compiler options for MJX).
Iteration i draws its randomness from fold_in(key, i): a run resumed from a checkpoint at
iteration i continues with exactly the keys an uninterrupted run would have used.

The MI profile of every batch, MI(y_t; R) per timestep, is measured here once with the run's
`MISettings`: it is a metric of every method and the input of the MI-weighted ones (Batch.mi_t).
"""
from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from mjx_mips.masking import masked_mean
from mjx_mips.methods import Batch, Method, SearchState
from mjx_mips.mi import MISettings
from mjx_mips.rollout import Rollout, make_rollout
from mjx_mips.task import TaskSpec

FIT_TARGETS = ("desired", "executed")


class Search(NamedTuple):
    method: Method
    init: Callable[[], SearchState]
    rollout_phase: Callable
    update_phase: Callable
    evaluate_phase: Callable
    iteration: Callable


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


def batch_of(ro: Rollout, W: Array, fit_to: str, mi: MISettings) -> Batch:
    """What a method sees of K rollouts: the fitted trajectories and rewards with invalid samples
    zeroed (non-finite entries must not reach any arithmetic: 0 * NaN = NaN), and the MI profile."""
    valid = ro.finite
    Y = ro.q_des if fit_to == "desired" else ro.q_joints
    Y = jnp.where(valid[:, None, None], Y, 0.0)
    rewards = jnp.where(valid[:, None], ro.rewards, 0.0)
    returns = jnp.where(valid, ro.returns, 0.0)
    return Batch(W, Y, rewards, returns, valid, mi.profile(Y, returns, mask=valid))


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


def make_search(
    task: TaskSpec,
    method: Method,
    mi: MISettings = MISettings(),
    fit_to: str = "desired",
    chunk_size: int | None = None,
    shard: bool = False,
    n_seeds: int = 1,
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
    the method's ask / tell are vmapped over seeds, and the S * K rollouts (and the S mean
    trajectories) are simulated in one call each. Metrics come back as [S] arrays.
    """
    if fit_to not in FIT_TARGETS:
        raise ValueError(f"fit_to={fit_to!r}: choose one of {', '.join(FIT_TARGETS)}")
    if n_seeds < 1:
        raise ValueError(f"n_seeds={n_seeds}: must be >= 1")
    mi.bins(method.batch)  # a ConfigError now rather than at the first trace
    promp0 = task.init_promp()
    K, S = method.batch, n_seeds
    sharding = batch_sharding(S * K) if shard else None
    rollout = make_rollout(task, chunk_size=chunk_size, sharding=sharding)
    over_seeds = (lambda f: f) if S == 1 else jax.vmap

    def simulate(W: Array) -> Rollout:
        """W [K, M] or, with seeds, [S, K, M]: one simulation of every row."""
        if S == 1:
            return rollout(W)
        ro = rollout(W.reshape((S * W.shape[1],) + W.shape[2:]))
        return jax.tree.map(lambda x: x.reshape((S, W.shape[1]) + x.shape[1:]), ro)

    def rollout_phase(state: SearchState, key: Array):
        W, state = over_seeds(method.ask)(key, state)
        if sharding is not None:
            W = jax.lax.with_sharding_constraint(W.reshape(S * K, -1), sharding).reshape(W.shape)
        return W, simulate(W), state

    def update_one(state: SearchState, W: Array, ro: Rollout):
        batch = batch_of(ro, W, fit_to, mi)
        state, info = method.tell(state, batch)
        metrics = sample_metrics(ro, batch.valid, batch.mi_t) | distribution_metrics(state) | info
        return state, metrics

    def evaluate_phase(state: SearchState) -> dict:
        mean = state.promp.mu_w[..., None, :]  # [1, M], or [S, 1, M]: the mean trajectory of each seed
        ro = simulate(mean)
        return {"mean_traj_reward": ro.returns[..., 0], "mean_traj_success": ro.success[..., 0].astype(jnp.float32)}

    def iteration(state: SearchState, key: Array):
        W, ro, state = rollout_phase(state, key)
        state, metrics = update_phase(state, W, ro)
        return state, metrics | evaluate_phase(state)

    def init() -> SearchState:
        state = method.init(promp0)
        return state if S == 1 else jax.tree.map(lambda x: jnp.broadcast_to(x, (S,) + jnp.shape(x)), state)

    update_phase = over_seeds(update_one)
    return Search(method, init, rollout_phase, update_phase, evaluate_phase, iteration)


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
