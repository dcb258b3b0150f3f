"""What a task is: a frozen, hashable dataclass naming a model, a horizon and a reward.

A `Task` is static configuration (every field a Python scalar, string or tuple), so it can be a
`jax.jit` static argument or a closure constant, and `dataclasses.replace(task, horizon=20)`
gives a consistent shorter variant (target times are phases, not indices).

Time grid: the ProMP has T = horizon points at phase z_t = t / (T - 1), i.e. at times
t * control_dt, t = 0 .. T-1; the movement lasts (T - 1) * control_dt seconds. Rollout record t
is the state at time t * control_dt (record 0 is the initial state), so q[t] is compared with
q_des[t] and a target at phase z is scored at `mjx_mips.task.record_at(z, T)`, the record
nearest z * (T - 1) (halves up).

Reward (per timestep, r [..., T]; the episode reward is R = sum_t r_t):

    r_t = - sum_j w_j [t == t_j] ||ee_t - p_j||            distance to each target, in m
          - accel_weight * ||a_t||^2 * control_dt           a_t = (qvel_t - qvel_{t-1}) / control_dt
          - contact_weight * pen_t                          pen_t: summed penetration depth, m

so the effort term approximates accel_weight * integral ||qdd||^2 dt whatever the control rate.
Everything here is pure jnp on arrays with arbitrary leading batch dimensions. `Task` implements
`mjx_mips.task.TaskSpec`, the interface the rollout engine and the search read.
"""
from __future__ import annotations

import dataclasses
import math
import pathlib

import jax
import jax.numpy as jnp
from jax import Array

from mjx_mips.promp import ProMP, basis, basis_derivative, make_promp
from mjx_mips.task import Score, record_at

ASSETS = pathlib.Path(__file__).resolve().parent / "assets"


@dataclasses.dataclass(frozen=True)
class Target:
    """A point the end effector must pass through at one phase of the movement.

    phase: in [0, 1]; 1.0 is the final record (a goal). point: (x, y, z) in m.
    weight: reward lost per metre of distance. tol: success needs distance <= tol (m).
    """

    name: str
    phase: float
    point: tuple[float, float, float]
    weight: float = 1.0
    tol: float = 0.01

    def __post_init__(self):
        if not 0.0 <= self.phase <= 1.0:
            raise ValueError(f"target {self.name!r}: phase={self.phase} must lie in [0, 1]")
        if len(self.point) != 3:
            raise ValueError(f"target {self.name!r}: point={self.point} must be (x, y, z)")


@dataclasses.dataclass(frozen=True)
class Task:
    """A ProMP policy-search task. All fields are static; see the module docstring for the reward.

    name, description: registry key and one line for tables.
    horizon: T, ProMP steps = rollout records. control_dt: s between records.
    substeps: physics steps per control step (physics timestep = control_dt / substeps; this
        overrides the MJCF's <option timestep>).
    n_basis: F, Gaussian basis functions per joint (M = D * F weights).
    joints: the D controlled joints (MJCF joint names), in ProMP dimension order.
    rest: [D] initial mean posture; the initial ProMP's mean trajectory is constant at rest.
    init_std: prior std of every weight of a joint, a scalar or [D] (rad, or task units).
    targets: via-points and goals.
    xml: MJCF file name under tasks/assets (or an absolute path); None for a physics-free task.
    ee_site: the MJCF site whose position is `ee`.
    accel_weight, contact_weight: the effort and collision terms of the reward.
    max_penetration: success also needs max_t pen_t <= this (m); inf where there are no contacts.
    velocity_feedforward: ctrl = q_des + ((kv + b) / kp) * qd_des (b: the joint's damping), so a
        position servo with force = kp (ctrl - q) - kv qdot on a joint damped by b applies exactly
        kp (q_des - q) + (kv + b) (qd_des - qdot).
        False: ctrl = q_des (the servo damps towards zero velocity and lags).
    basis_width: std of each Gaussian basis in phase units (None: the centre spacing).
    action_scale: Brax environment: rad of joint target offset per unit action.
    solver_iterations, ls_iterations: the constraint solver's iterations and line-search
        iterations per physics step (overriding the MJCF's <option iterations, ls_iterations>;
        None: the MJCF's). MJX runs them for every world whose solve has not converged, so on a
        task with contacts or limits they are what a constraint row costs; a task without
        constraint rows never runs the solver (mjx_mips.unused_physics).
    """

    name: str
    description: str
    horizon: int
    control_dt: float
    substeps: int
    n_basis: int
    joints: tuple[str, ...]
    rest: tuple[float, ...]
    init_std: float | tuple[float, ...]
    targets: tuple[Target, ...]
    xml: str | None = None
    ee_site: str = "ee"
    accel_weight: float = 0.0
    contact_weight: float = 0.0
    max_penetration: float = math.inf
    velocity_feedforward: bool = True
    basis_width: float | None = None
    action_scale: float = 0.5
    solver_iterations: int | None = None
    ls_iterations: int | None = None

    def __post_init__(self):
        if self.horizon < 2:
            raise ValueError(f"task {self.name!r}: horizon={self.horizon} needs at least 2 steps")
        if self.substeps < 1:
            raise ValueError(f"task {self.name!r}: substeps={self.substeps} must be >= 1")
        if not self.control_dt > 0:
            raise ValueError(f"task {self.name!r}: control_dt={self.control_dt} must be > 0")
        if len(self.rest) != len(self.joints):
            raise ValueError(f"task {self.name!r}: rest has {len(self.rest)} entries for {len(self.joints)} joints")
        if isinstance(self.init_std, tuple) and len(self.init_std) != len(self.joints):
            raise ValueError(f"task {self.name!r}: init_std has {len(self.init_std)} entries for {len(self.joints)} joints")
        for name in ("solver_iterations", "ls_iterations"):
            value = getattr(self, name)
            if value is not None and (not isinstance(value, int) or isinstance(value, bool) or value < 1):
                raise ValueError(f"task {self.name!r}: {name}={value!r} must be None (the MJCF's) or an integer >= 1")

    # ---- sizes and time ------------------------------------------------------------------
    @property
    def physics(self) -> bool:
        """False for a task whose rollout is its desired trajectory (no MJCF)."""
        return self.xml is not None

    @property
    def n_dims(self) -> int:
        """D, the number of controlled joints (ProMP dimensions)."""
        return len(self.joints)

    @property
    def n_weights(self) -> int:
        """M = D * F."""
        return self.n_dims * self.n_basis

    @property
    def duration(self) -> float:
        """Seconds from the first to the last record: (T - 1) * control_dt."""
        return (self.horizon - 1) * self.control_dt

    @property
    def timestep(self) -> float:
        """Physics timestep, control_dt / substeps."""
        return self.control_dt / self.substeps

    @property
    def target_indices(self) -> tuple[int, ...]:
        """The record at which each target is scored (`record_at` of its phase)."""
        return tuple(record_at(tg.phase, self.horizon) for tg in self.targets)

    # ---- the policy ------------------------------------------------------------------------
    def basis(self) -> tuple[Array, Array]:
        """(phi [T, F], dphi [T, F] in 1/s) of this task's horizon and duration."""
        phi = basis(self.horizon, self.n_basis, self.basis_width)
        dphi = basis_derivative(self.horizon, self.n_basis, self.duration, self.basis_width)
        return phi, dphi

    def init_promp(self) -> ProMP:
        """Initial search distribution: mean trajectory constant at `rest`, diagonal Sigma_w.

        The basis rows sum to one, so mu_w = rest repeated F times gives y_t = rest for all t.
        """
        mu_w = jnp.repeat(jnp.asarray(self.rest, jnp.float32), self.n_basis)
        std = jnp.asarray(self.init_std, jnp.float32)
        return make_promp(
            self.horizon, self.n_basis, self.n_dims, self.duration,
            mu_w=mu_w, weight_std=std, width=self.basis_width,
        )

    # ---- the model -------------------------------------------------------------------------
    @property
    def xml_path(self) -> pathlib.Path:
        if self.xml is None:
            raise ValueError(f"task {self.name!r} has no physics model (xml=None)")
        p = pathlib.Path(self.xml)
        return p if p.is_absolute() else ASSETS / p

    def load_model(self):
        """The MuJoCo model with its timestep set to control_dt / substeps and the solver's
        iterations to the task's (where it sets them). -> mujoco.MjModel, or None for a
        physics-free task."""
        import mujoco

        if not self.physics:
            return None
        path = self.xml_path
        if not path.is_file():
            raise ValueError(f"task {self.name!r}: MJCF file {path} does not exist")
        m = mujoco.MjModel.from_xml_path(str(path))
        m.opt.timestep = self.timestep
        if self.solver_iterations is not None:
            m.opt.iterations = self.solver_iterations
        if self.ls_iterations is not None:
            m.opt.ls_iterations = self.ls_iterations
        return m

    # ---- reward and success ----------------------------------------------------------------
    def _target_arrays(self) -> tuple[Array, Array, Array, Array]:
        idx = jnp.asarray(self.target_indices, jnp.int32).reshape(-1)
        P = jnp.asarray([tg.point for tg in self.targets], jnp.float32).reshape(-1, 3)
        w = jnp.asarray([tg.weight for tg in self.targets], jnp.float32).reshape(-1)
        tol = jnp.asarray([tg.tol for tg in self.targets], jnp.float32).reshape(-1)
        return idx, P, w, tol

    def step_reward(self, t: Array | int, ee: Array, acc: Array, penetration: Array | float = 0.0,
                    qpos: Array | None = None, qvel: Array | None = None) -> Array:
        """Reward of record t. t: scalar index (may be traced), ee [..., 3], acc [..., nv],
        penetration [...] (m); qpos [..., nq] and qvel [..., nv], the record's state, for a task
        that scores more than the end effector (unused here). -> [...]."""
        idx, P, w, _ = self._target_arrays()
        dist = jnp.linalg.norm(ee[..., None, :] - P, axis=-1)  # [..., J]
        hit = (jnp.asarray(t) == idx).astype(ee.dtype)
        r = -jnp.sum(w * hit * dist, axis=-1)
        r = r - self.accel_weight * self.control_dt * jnp.sum(acc**2, axis=-1)
        return r - self.contact_weight * penetration

    def rewards(self, ee: Array, qvel: Array, penetration: Array | None = None) -> Array:
        """Per-timestep rewards. ee [..., T, 3], qvel [..., T, nv], penetration [..., T] -> [..., T]."""
        acc = jnp.diff(qvel, axis=-2, prepend=qvel[..., :1, :]) / self.control_dt
        if penetration is None:
            penetration = jnp.zeros(ee.shape[:-1], ee.dtype)
        t = jnp.arange(ee.shape[-2])
        return jax.vmap(self.step_reward, in_axes=(0, -2, -2, -1), out_axes=-1)(t, ee, acc, penetration)

    def target_errors(self, ee: Array) -> Array:
        """Distance to each target at its record. ee [..., T, 3] -> [..., J] (m)."""
        idx, P, _, _ = self._target_arrays()
        return jnp.linalg.norm(ee[..., idx, :] - P, axis=-1)

    def success(self, ee: Array, penetration: Array | None = None) -> Array:
        """Every target within its tol (and no penetration beyond max_penetration). -> [...] bool."""
        _, _, _, tol = self._target_arrays()
        ok = jnp.all(self.target_errors(ee) <= tol, axis=-1)
        if penetration is not None and math.isfinite(self.max_penetration):
            ok = ok & (jnp.max(penetration, axis=-1) <= self.max_penetration)
        return ok

    def at_iteration(self, iteration: int) -> "Task":
        """The task in effect at a search iteration (`TaskSpec.at_iteration`): this one, always."""
        return self

    def score(self, ee: Array, qvel: Array, penetration: Array, qpos: Array | None = None) -> Score:
        """Rewards, target errors and success together (`TaskSpec.score`; these tasks score the end
        effector alone, so qpos is unused)."""
        return Score(self.rewards(ee, qvel, penetration), self.target_errors(ee), self.success(ee, penetration))
