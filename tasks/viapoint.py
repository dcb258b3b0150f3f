"""viapoint: the planar 5-link arm passes its end effector through a via-point at mid-episode.

T = 100 records at control_dt = 0.02 s (1.98 s), 2 physics substeps (0.01 s), D = 5, F = 10
(M = 50). Initial ProMP: mean constant at the rest posture (0, 0.4, 0.4, 0.4, 0.4) rad, weight
std 0.3 rad. Reward: -||ee - (0.70, 0.30, 0)|| (m) at record 50 (phase 0.5) minus the effort
term 1e-5 * ||qdd||^2 * dt per record. The end position is free. Success: via error <= 1 cm.
"""
from . import _planar as P
from .base import Target

TASK = P.planar_task(
    "viapoint",
    "planar 5-link arm through a 2-D via-point at mid-episode, end free",
    targets=(Target("via", 0.5, (0.70, 0.30, 0.0), weight=1.0, tol=0.01),),
)
