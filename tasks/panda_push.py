"""panda_push: the Franka Panda pushes a box across a table to a target position and yaw with a rod
held in its hand; fancy_gym's BoxPushingDense (Otto et al., ALRhub/fancy_gym) is the anchor.

The scene (tasks/_panda.py `push_model`): gymnasium-robotics' Panda on a table top at z = -0.02 m, a
rod in its hand (a capsule of radius 1 cm along the hand's axis, its tip `rod_tip` 0.2 m from the
hand), a 2 kg tray 0.1 m square with 9 cm walls (fancy_gym's box) on a free joint, starting at
(0.40, 0.30) with yaw 0; the target drawn as a marker. Contacts only between the rod and the box's
five boxes, the rod and the table, and the box's base and the table (frictions: fancy_gym's 0.3 on
the box).

T = 100 records at control_dt = 0.02 s (1.98 s; fancy_gym: 100 steps of 0.02 s), 4 physics substeps
(0.005 s), D = 7 arm joints, F = 8 (M = 56). Initial ProMP: mean constant at the start posture
`REST` (inverse kinematics: the rod vertical, its tip 5.5 cm above the box's centre, inside the
tray, as fancy_gym resets it), weight std 0.05 rad.

Reward per record (fancy_gym's dense reward, term by term; R = sum over the T records):
    r_t = -2 clip(||box_t - tip_t||, 0.05, 100)       rod tip to box centre, m
          - 3.5 ||box_t - target||                     box to target position, m
          - rot(box_t, target) / pi                    2 arccos |<q_box, q_target>|, rad
          - 1e-5 ||qdd_t||^2 dt                        effort (fancy_gym: 5e-4 ||torque / 10||^2)
          - sum_j (q_j - q_max,j)^+ + (q_min,j - q_j)^+ + (|qd_j| - qd_max,j)^+   joint limits
with the Panda's limits (positions: the model's ranges; velocities: Franka's 2.175 / 2.61 rad/s).
What differs from fancy_gym: the energy term is on joint accelerations (the rollout records no
torques), and fancy_gym's penalty for a rod tilted beyond 45 degrees is left out (the rollout
records the tip's position, not the hand's orientation; the start posture holds the rod vertical).
Success (fancy_gym's): at the last record the box within 5 cm of the target and within 0.5 rad of
its orientation. target_error [..., 2]: (position error in m, rotation error in rad) at the last record.
"""
from __future__ import annotations

import dataclasses
import math

import jax.numpy as jnp
from jax import Array

from mjx_mips.promp import ProMP, condition
from mjx_mips.task import Score

from . import _panda as P
from .base import Target

BOX_START = (0.40, 0.30)  # fancy_gym's box start (x, y), yaw 0
TARGET = (0.55, 0.00, math.pi / 4)  # (x, y, yaw): 0.34 m away (fancy_gym draws >= 0.3 m), a quarter turn of the tray's symmetry
# The start posture: rod vertical, tip at (0.40, 0.30, 0.045), found by damped least squares in
# float64 from the ready posture (tests/test_panda.py checks where it puts the tip).
REST = (0.2777, 0.1826, 0.3563, -2.3984, -0.1165, 0.9966, 1.9933)
Q_MIN = (-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -1.6573, -2.8973)  # the model's joint ranges
Q_MAX = (2.8973, 1.7628, 2.8973, -0.4, 2.8973, 2.1127, 2.8973)
QD_MAX = (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61)  # Franka's joint velocity limits, rad/s
START_STD = 1e-3  # rad: the start posture's spread in the initial ProMP (the tip within ~1 mm)
BOX_QPOS = 7  # qpos address of the box's free joint: (x, y, z, qw, qx, qy, qz) after the 7 arm joints


@dataclasses.dataclass(frozen=True)
class PushTask(P.PandaTask):
    """The box-pushing task (module docstring). box_start: (x, y) m; target: (x, y, yaw) m, rad;
    pos_tol (m) and rot_tol (rad): success at the last record."""

    box_start: tuple[float, float] = BOX_START
    target: tuple[float, float, float] = TARGET
    pos_tol: float = 0.05
    rot_tol: float = 0.5

    def load_model(self):
        return self._solver_set(P.push_model(self.timestep, self.box_start, self.target, self.solver_iterations))

    def init_promp(self) -> ProMP:
        """The reaching tasks' initial ProMP (mean constant at `rest`, std `init_std` per weight)
        conditioned on starting at `rest` (std START_STD): every sample starts with the rod in the
        tray, as fancy_gym's ProMPs start at the robot's posture (their basis is zero at the start)."""
        base = super().init_promp()
        D = self.n_dims
        return condition(base, 0, jnp.asarray(self.rest, jnp.float32), START_STD**2 * jnp.eye(D, dtype=jnp.float32))

    def _target_pose(self) -> tuple[Array, Array]:
        x, y, yaw = self.target
        pos = jnp.asarray((x, y, P.TABLE_Z + P.BOX_BASE_HALF_HEIGHT), jnp.float32)
        quat = jnp.asarray(P.yaw_quat(yaw), jnp.float32)
        return pos, quat

    def box_errors(self, qpos: Array) -> tuple[Array, Array]:
        """Box to target: position error (m) and rotation angle (rad). qpos [..., nq] -> ([...], [...])."""
        pos, quat = self._target_pose()
        box = qpos[..., BOX_QPOS:BOX_QPOS + 3]
        q = qpos[..., BOX_QPOS + 3:BOX_QPOS + 7]
        q = q / jnp.linalg.norm(q, axis=-1, keepdims=True)
        # |<p, q>| can round past 1 in float32: clipped, so the angle is never NaN
        rot = 2.0 * jnp.arccos(jnp.clip(jnp.abs(jnp.sum(q * quat, axis=-1)), 0.0, 1.0))
        return jnp.linalg.norm(box - pos, axis=-1), rot

    def step_reward(self, t, ee, acc, penetration=0.0, qpos=None, qvel=None) -> Array:
        """Reward of one record (module docstring); t and penetration unused (the contacts are the
        push itself). ee [..., 3] (the rod tip), acc [..., nv], qpos [..., nq], qvel [..., nv] -> [...]."""
        box = qpos[..., BOX_QPOS:BOX_QPOS + 3]
        pos_err, rot = self.box_errors(qpos)
        q, qd = qpos[..., :7], qvel[..., :7]
        limits = (jnp.maximum(q - jnp.asarray(Q_MAX), 0.0) + jnp.maximum(jnp.asarray(Q_MIN) - q, 0.0)
                  + jnp.maximum(jnp.abs(qd) - jnp.asarray(QD_MAX), 0.0))
        return (-2.0 * jnp.clip(jnp.linalg.norm(box - ee, axis=-1), 0.05, 100.0) - 3.5 * pos_err - rot / math.pi
                - self.accel_weight * self.control_dt * jnp.sum(acc**2, axis=-1) - jnp.sum(limits, axis=-1))

    def rewards(self, ee: Array, qvel: Array, penetration: Array | None = None, qpos: Array | None = None) -> Array:
        """Per-record rewards. ee [..., T, 3], qvel [..., T, nv], qpos [..., T, nq] -> [..., T]."""
        acc = jnp.diff(qvel, axis=-2, prepend=qvel[..., :1, :]) / self.control_dt
        return self.step_reward(None, ee, acc, None, qpos, qvel)

    def score(self, ee: Array, qvel: Array, penetration: Array, qpos: Array | None = None) -> Score:
        """(`TaskSpec.score`) rewards [..., T]; target_error [..., 2] = (position m, rotation rad) at
        the last record; success: both within pos_tol and rot_tol."""
        pos_err, rot = self.box_errors(qpos[..., -1, :])
        errors = jnp.stack([pos_err, rot], axis=-1)
        return Score(self.rewards(ee, qvel, penetration, qpos), errors, (pos_err <= self.pos_tol) & (rot <= self.rot_tol))


TASK = PushTask(
    name="panda_push",
    description="Franka Panda pushes a box with a rod to a target position and yaw (fancy_gym's BoxPushingDense reward)",
    horizon=100,
    control_dt=0.02,
    substeps=4,
    n_basis=8,
    joints=P.JOINTS,
    rest=REST,
    init_std=0.05,
    # the box's goal, for drawings and tables (the score above is the task's own)
    targets=(Target("box", 1.0, (TARGET[0], TARGET[1], P.TABLE_Z + P.BOX_BASE_HALF_HEIGHT), weight=3.5, tol=0.05),),
    xml=P.SOURCE,
    ee_site="rod_tip",
    accel_weight=1e-5,
    solver_iterations=8,  # the least that gives MuJoCo C's converged box paths (docs/tasks.md)
)
