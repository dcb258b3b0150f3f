"""The episodic black-box interface: K weight vectors of a task's ProMP in, K episode returns out.

    from mjx_mips.episodic import evaluate, weight_layout
    from mjx_mips.tasks import get_task
    task = get_task("viapoint")
    promp0 = task.init_promp()               # where the methods start: mu_w [M], Sigma_w [M, M]
    layout = weight_layout(task)             # M = D * F weights, dimension-major: w[d * F + f]
    returns, info = evaluate(task, W, key)   # W [K, M] -> returns [K] (higher is better), info: Rollout

This is how every method of the package meets a task: the search's rollout phase goes through
`make_evaluate` (mjx_mips/search.py), so an optimizer written against `evaluate` is compared on the
same episodes, rewards and success criteria as the methods here. `evaluate` is pure and runs
compiled as it is; to fuse it into a program of your own, jit that program with the task static
and MJX's compiler options, `mjx_mips.backend.jit(fn, static_argnums=0)` (plain jax.jit works
too, but jaxlib 0.10's CPU compiler then takes minutes over MJX), and vmap it over leading axes
of W and key.

A weight vector w is the ProMP's: joint d's desired trajectory is q_des[:, d] = phi @ w[d*F:(d+1)*F]
(phi [T, F] the task's basis, `task.basis()`), tracked by the task's position servos in MJX (see
`mjx_mips.rollout`). returns[k] = sum_t rewards[k, t]; a rollout whose simulation diverged
(info.finite[k] False) gets returns[k] = -inf, so that it ranks last and cannot pass as a number.
`key` is the episode's randomness; the tasks of this package are deterministic (the same W gives
the same returns) and ignore it, and it is in the signature so that stochastic tasks fit the same
interface.
"""
from __future__ import annotations

import functools
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from mjx_mips.rollout import Rollout, make_rollout
from mjx_mips.task import TaskSpec


class WeightLayout(NamedTuple):
    """Where each joint's basis weights sit in w [M]: w[d * n_basis + f] is basis function f of
    joint d = joints[d]. names [M]: "joint[f]" for each weight."""

    joints: tuple[str, ...]
    n_basis: int
    n_weights: int
    names: tuple[str, ...]

    def index(self, joint: str, f: int) -> int:
        """The position in w of basis function f of `joint`."""
        if not 0 <= f < self.n_basis:
            raise ValueError(f"basis function f={f}: must be in 0..{self.n_basis - 1}")
        return self.joints.index(joint) * self.n_basis + f


def check_task(task) -> None:
    """A task object, not its name (a string) or anything else: the one-line TypeError of every
    entry point here (evaluate, make_evaluate, weight_layout), where an attribute read on a name
    raised AttributeError."""
    if isinstance(task, str):
        raise TypeError(f"task={task!r}: need a task object, not its name: get_task({task!r}) makes one")
    if not all(hasattr(task, a) for a in ("n_weights", "basis", "joints", "name")):
        raise TypeError(f"task of type {type(task).__name__}: need a task object (mjx_mips.tasks.get_task, the TaskSpec protocol)")


def weight_layout(task: TaskSpec) -> WeightLayout:
    """The layout of the task's ProMP weights (M = D * F, dimension-major). Raises TypeError
    (check_task) for a task name."""
    check_task(task)
    D = len(task.joints)
    F = task.n_weights // D
    names = tuple(f"{j}[{f}]" for j in task.joints for f in range(F))
    return WeightLayout(tuple(task.joints), F, task.n_weights, names)


@jax.jit
def _returns(ro: Rollout) -> Array:
    """Episode returns [K], -inf where the simulation diverged."""
    return jnp.where(ro.finite, ro.returns, -jnp.inf)


def make_evaluate(task: TaskSpec, chunk_size: int | None = None, sharding=None, physics: str = "jax") -> Callable:
    """evaluate for one task, built once: (W [K, M], key) -> (returns [K], Rollout). The MJCF is
    loaded and checked here (ValueError on a mismatch); chunk_size, sharding and physics ("jax":
    MJX's JAX implementation, "warp": MuJoCo Warp) as in `mjx_mips.rollout.make_rollout`. Raises
    TypeError (check_task) for a task name."""
    check_task(task)
    simulate = make_rollout(task, chunk_size=chunk_size, sharding=sharding, physics=physics)

    def evaluate_w(W: Array, key: Array | None = None) -> tuple[Array, Rollout]:
        del key  # the tasks here are deterministic (module docstring)
        ro = simulate(W)
        return _returns(ro), ro

    return evaluate_w


@functools.lru_cache(maxsize=32)
def _evaluator(task: TaskSpec) -> Callable:
    return make_evaluate(task)


def check_inputs(task, W) -> None:
    """What evaluate needs of its inputs, from their types and shapes alone (so also under jit and
    vmap): a task object, and W [K, M] of real floating numbers with M = task.n_weights. Raises
    TypeError / ValueError in one line naming the value and what is allowed."""
    check_task(task)
    dtype = getattr(W, "dtype", None)
    if dtype is None or not jnp.issubdtype(dtype, jnp.floating):
        raise TypeError(f"W of dtype {dtype}: need real floating weights (float32; complex, integer and object arrays are refused)")
    if len(W.shape) != 2 or W.shape[1] != task.n_weights:
        raise ValueError(f"W of shape {tuple(W.shape)}: need [K, M] with M = {task.name}'s n_weights = {task.n_weights}")


def evaluate(task: TaskSpec, W: Array, key: Array | None = None) -> tuple[Array, Rollout]:
    """Episode returns of K weight vectors on `task`. W [K, M] real floating, key: a PRNG key
    (unused by the deterministic tasks here) -> (returns [K], info: the Rollout: rewards [K, T],
    success [K], target_error [K, J], ee [K, T, 3], q_des / q_joints [K, T, D], finite [K], ...).
    Raises TypeError / ValueError (check_inputs) on a task name, complex or integer W, or a
    shape that is not [K, M]."""
    W = W if hasattr(W, "dtype") else jnp.asarray(W)  # nested lists as arrays, then checked like them
    check_inputs(task, W)
    return _evaluator(task)(W, key)
