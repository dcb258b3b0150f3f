"""panda_reach: the Franka Panda (tasks/_panda.py, gymnasium-robotics' model) moves its end effector
through a task-space via-point at mid-movement to a goal.

T = 100 records at control_dt = 0.02 s (1.98 s), 2 physics substeps (0.01 s), D = 7 arm joints,
F = 8 (M = 56). A joint-space ProMP over the seven arm joints commands the Panda's position servos
(ctrl = q_des + ((kv + b) / kp) qd_des, b the joint damping: the servos have no kv of their own, the
joints' damping of 100 / 10 N m s/rad brakes them instead). Initial ProMP: mean constant at the
ready posture (0, -pi/4, 0, -3pi/4, 0, 0, pi/4) (the end effector at (0.307, 0, 0.487) m, the hand
pointing down), weight std 0.3 rad. Reward: -||ee_50 - (0.45, 0.20, 0.35)|| - ||ee_99 - (0.35,
-0.25, 0.25)|| (m) minus the effort term 1e-5 * ||qdd||^2 * dt per record. Success: both errors
<= 1 cm. Joint limits, force limits and the arm's weight (compensated) are the robot's; no contacts.
"""
from . import _panda as P
from .base import Target

VIA_POINT = (0.45, 0.20, 0.35)
GOAL_POINT = (0.35, -0.25, 0.25)


def panda_reach_task(name: str, description: str, targets, cls=None, **extra):
    """A reaching task of the Panda with this module's settings; only its targets differ.
    cls: a PandaTask subclass to build (default PandaTask), extra: its own fields."""
    return (cls or P.PandaTask)(
        name=name,
        description=description,
        horizon=100,
        control_dt=0.02,
        substeps=2,
        n_basis=8,
        joints=P.JOINTS,
        rest=P.READY,
        init_std=0.3,
        targets=tuple(targets),
        xml=P.SOURCE,
        ee_site=P.EE_SITE,
        accel_weight=1e-5,
        solver_iterations=2,  # the joint limits' rows: 1 leaves the hand 12 mm off at a limit (docs/tasks.md)
        **extra,
    )


VIA = Target("via", 0.5, VIA_POINT, weight=1.0, tol=0.01)
GOAL = Target("goal", 1.0, GOAL_POINT, weight=1.0, tol=0.01)
TASK = panda_reach_task("panda_reach", "Franka Panda (gymnasium-robotics) through a task-space via-point to a goal", (VIA, GOAL))
