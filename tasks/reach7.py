"""reach7: a 7-DoF Panda-like arm (assets/arm7.xml) through a 3-D via-point to a 3-D goal.

T = 100 records at control_dt = 0.02 s (1.98 s), 2 physics substeps (0.01 s), D = 7, F = 8
(M = 56). Initial ProMP: mean constant at the Panda's ready posture
(0, -pi/4, 0, -3pi/4, 0, pi/2, pi/4) (end effector at (0.31, 0, 0.49) m), weight std 0.3 rad.
Reward: -||ee_50 - (0.45, 0.20, 0.45)|| - ||ee_99 - (0.30, -0.20, 0.35)|| (m) minus the effort
term 1e-5 * ||qdd||^2 * dt per record. Success: both errors <= 1 cm.
"""
import math

from .base import Target, Task

TASK = Task(
    name="reach7",
    description="7-DoF Panda-like arm through a 3-D via-point (mid-episode) to a 3-D goal",
    horizon=100,
    control_dt=0.02,
    substeps=2,
    n_basis=8,
    joints=("j1", "j2", "j3", "j4", "j5", "j6", "j7"),
    rest=(0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4),
    init_std=0.3,
    targets=(
        Target("via", 0.5, (0.45, 0.20, 0.45), weight=1.0, tol=0.01),
        Target("goal", 1.0, (0.30, -0.20, 0.35), weight=1.0, tol=0.01),
    ),
    xml="arm7.xml",
    accel_weight=1e-5,
)
