"""hole_insert: the planar 5-link arm slides its last two links into a slot (assets/hole_insert.xml);
contacts on. The insertion task set up as ProMP users set one up: the start at the slot's mouth.

The slot is hole's (x = 0.55 .. 0.90 along +x at y = 0, inner wall surfaces at y = +-0.055,
back wall at x = 0.92); only links 4 and 5 collide with the walls. The goal (0.82, 0, 0) lies at
the bottom of the slot, so the last two links must slide in along its axis (3.5 cm of play on
either side).

T = 100 records at control_dt = 0.02 s (1.98 s), 2 physics substeps (0.01 s), D = 5, F = 10
(M = 50). Initial ProMP: mean constant at the start posture (2.0, -1.924, -1.477, 1.401, 0) rad,
the pre-insertion pose at the slot's mouth (end effector at (0.55, 0), links 4-5 on the slot's
axis, 3.5 cm from either wall; the straight joint path from there to a slot posture keeps 2.7 cm
of that play), weight std 0.3 rad. Reward: -||ee_99 - goal|| (m) - 5 * pen_t per record (pen_t:
summed penetration depth of links 4-5 into the walls, m; continuous in the weights, which
tests/test_hole_insert.py checks) - effort 1e-5 * ||qdd||^2 * dt. Success: goal error <= 1 cm and
max_t pen_t <= 1 mm.

What it changes against `hole` (tasks/hole.py, kept as it was): hole starts above the slot
(1.2, -0.15, -0.15, -0.15, -0.15) with 4 substeps and links 3-5 in contact, and every method
stalls on top of the slot's upper wall, at an edge of the reward that an unscored contact in the
last control interval makes (results/README.md): hole shows where reward-weighted search gets
stuck, hole_insert whether a method can do the insertion.
"""
from . import _planar as P
from .base import Target, Task

TASK = Task(
    name="hole_insert",
    description="planar 5-link arm slides its last two links into a slot from its mouth, contact penalty",
    horizon=P.HORIZON,
    control_dt=P.CONTROL_DT,
    substeps=P.SUBSTEPS,
    n_basis=P.N_BASIS,
    joints=P.JOINTS,
    rest=(2.0, -1.924, -1.477, 1.401, 0.0),
    init_std=P.INIT_STD,
    targets=(Target("goal", 1.0, (0.82, 0.0, 0.0), weight=1.0, tol=0.01),),
    xml="hole_insert.xml",
    accel_weight=P.ACCEL_WEIGHT,
    contact_weight=5.0,
    max_penetration=1e-3,
)
