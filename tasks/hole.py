"""hole: the planar 5-link arm reaches into a slot (assets/hole.xml); contacts on.

The slot runs along +x at y = 0 between two walls (x = 0.55 .. 0.90, inner surfaces at
y = +-0.055) closed by a back wall at x = 0.92; links 3-5 collide with the walls. The goal
(0.82, 0, 0) lies at the bottom of the slot, so the last two links must enter aligned with it.

T = 100 records at control_dt = 0.02 s (1.98 s), 4 physics substeps (0.005 s, for stiff
contacts), D = 5, F = 10 (M = 50). Initial ProMP: mean constant at the rest posture
(1.2, -0.15, -0.15, -0.15, -0.15) rad (end effector at (0.61, 0.77), 0.8 m from the goal and
>= 0.4 m from the walls, so only ~0.5 % of initial samples start in contact), weight std
0.3 rad. Reward: -||ee_99 - goal|| (m) - 5 * pen_t per record (pen_t: summed penetration
depth of the arm into the walls, m) - effort 1e-5 * ||qdd||^2 * dt. Success: goal error
<= 1 cm and max_t pen_t <= 1 mm.
"""
from . import _planar as P
from .base import Target, Task

TASK = Task(
    name="hole",
    description="planar 5-link arm into a slot, contact penalty (the contact-rich task)",
    horizon=P.HORIZON,
    control_dt=P.CONTROL_DT,
    substeps=4,
    n_basis=P.N_BASIS,
    joints=P.JOINTS,
    rest=(1.2, -0.15, -0.15, -0.15, -0.15),
    init_std=P.INIT_STD,
    targets=(Target("goal", 1.0, (0.82, 0.0, 0.0), weight=1.0, tol=0.01),),
    xml="hole.xml",
    accel_weight=P.ACCEL_WEIGHT,
    contact_weight=5.0,
    max_penetration=1e-3,
)
