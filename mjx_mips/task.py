"""What the core needs of a task: the declared interface between `tasks/` and `mjx_mips`.

The rollout engine and the search read a task only through `TaskSpec`; everything else a task
carries (its targets, reward weights, MJCF file name, Brax settings) stays in `tasks/`.
`mjx_mips.tasks.Task` implements it; any object with these members can be searched on, and
`mjx_mips.tasks.register` takes it.

Time grid: T = horizon records at phase z_t = t / (T - 1); record 0 is the initial state. A
quantity tied to a phase (a via-point, a target) belongs to the record `record_at(phase, T)`.
"""
from __future__ import annotations

import math
from typing import Any, NamedTuple, Protocol, runtime_checkable

from jax import Array

from mjx_mips.promp import ProMP


def record_at(phase: float, horizon: int) -> int:
    """The record of a phase in [0, 1]: the nearest to phase * (T - 1), halves rounded up
    (phase 0.5 of T = 100 is record 50)."""
    return int(math.floor(phase * (horizon - 1) + 0.5))


class Score(NamedTuple):
    """A task's verdict on rollouts. rewards [..., T]; target_error [..., J] (m, one entry per
    target, at its record); success [...] bool."""

    rewards: Array
    target_error: Array
    success: Array


@runtime_checkable
class TaskSpec(Protocol):
    """The members of a task that mjx_mips reads.

    name: registry key, for messages and run folders. description: one line for tables.
    horizon: T records. control_dt: s between records. substeps: physics steps per control step.
    n_weights: M, the ProMP's weights (D joints x F basis functions).
    joints: the D controlled MJCF joints, in ProMP dimension order. ee_site: the MJCF site whose
    position is the end effector. velocity_feedforward: servo control ctrl = q_des + (kv/kp) qd_des
    (else ctrl = q_des).
    """

    name: str
    description: str
    horizon: int
    control_dt: float
    n_weights: int
    substeps: int
    joints: tuple[str, ...]
    ee_site: str
    velocity_feedforward: bool

    def basis(self) -> tuple[Array, Array]:
        """(phi [T, F], dphi [T, F] in 1/s): the ProMP basis on this task's time grid."""

    def init_promp(self) -> ProMP:
        """The initial search distribution."""

    def load_model(self) -> Any:
        """The mujoco.MjModel to simulate (timestep set, and the solver's iterations where the task
        sets them: the physics is the task's), or None for a task without physics, whose rollout
        is its desired trajectory."""

    def score(self, ee: Array, qvel: Array, penetration: Array, qpos: Array) -> Score:
        """Rewards, target errors and success of rollouts: ee [..., T, 3] (m), qvel [..., T, nv],
        penetration [..., T] (m), qpos [..., T, nq] (the whole state's positions: an object's pose
        too, e.g. a pushed box's free joint) -> Score."""

    def at_iteration(self, iteration: int) -> "TaskSpec":
        """The task in effect at this search iteration (hashable): the task itself, except for a
        task whose targets change during a search (e.g. a goal that appears). The physics (model,
        substeps, joints) must be the same for every iteration."""


def missing_members(obj: Any) -> list[str]:
    """The TaskSpec members obj lacks (empty for a TaskSpec)."""
    members = [m for m in TaskSpec.__annotations__] + [m for m in vars(TaskSpec) if not m.startswith("_") and callable(vars(TaskSpec)[m])]
    return sorted(m for m in set(members) if not hasattr(obj, m))
