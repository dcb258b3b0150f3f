"""viapoint_goal: the planar 5-link arm through a via-point at mid-episode, then to a goal.

As `viapoint` (T = 100, dt = 0.02 s, 2 substeps, D = 5, F = 10, same initial ProMP and effort
term), plus a goal (0.20, 0.70, 0) scored at the last record. Reward: -||ee_50 - via||
- ||ee_99 - goal|| (m) - effort. Success: both errors <= 1 cm.
"""
from . import _planar as P
from .base import Target

TASK = P.planar_task(
    "viapoint_goal",
    "planar 5-link arm through a 2-D via-point at mid-episode and to a goal at the end",
    targets=(
        Target("via", 0.5, (0.70, 0.30, 0.0), weight=1.0, tol=0.01),
        Target("goal", 1.0, (0.20, 0.70, 0.0), weight=1.0, tol=0.01),
    ),
)
