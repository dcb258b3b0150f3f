"""multi_viapoint: the planar 5-link arm through three via-points at phases 0.25, 0.5, 0.75.

As `viapoint` (T = 100, dt = 0.02 s, 2 substeps, D = 5, F = 10, same initial ProMP and effort
term). Via-points (0.80, 0.35), (0.55, 0.10), (0.30, 0.45) m, scored at records 25, 50, 74.
The end position is free. Reward: minus the summed distances (m) - effort. Success: all three
errors <= 1 cm.
"""
from . import _planar as P
from .base import Target

TASK = P.planar_task(
    "multi_viapoint",
    "planar 5-link arm through three 2-D via-points at phases 0.25, 0.5, 0.75",
    targets=(
        Target("via1", 0.25, (0.80, 0.35, 0.0), weight=1.0, tol=0.01),
        Target("via2", 0.50, (0.55, 0.10, 0.0), weight=1.0, tol=0.01),
        Target("via3", 0.75, (0.30, 0.45, 0.0), weight=1.0, tol=0.01),
    ),
)
