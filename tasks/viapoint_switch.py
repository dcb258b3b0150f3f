"""viapoint_switch: the planar 5-link arm through a via-point; after a given iteration of the search
a goal at the end of the movement starts to count as well.

Four registered tasks differ only in that iteration: `viapoint_switch` (20, SWITCH_ITERATION),
`viapoint_switch50` (50), `viapoint_switch100` (100) and `viapoint_switch200` (200), all made by
`switch_task`, so that the
gain of a search that kept the end's exploration can be measured against how long the end was
ignored. Until the switch iteration the task is `viapoint` (via-point (0.70, 0.30, 0) at record 50,
the end free); from then on it is `viapoint_goal`'s reward, via-point and goal (0.20, 0.70, 0) at
the last record. A search that kept exploring the end point while the end did not matter has
samples near the new goal when it appears; one that let the end's variance collapse must widen
it again. Success before the switch: via error <= 1 cm; after: both errors <= 1 cm. Same arm,
horizon, timing and initial ProMP as `viapoint` (tasks/_planar.py).
"""
from __future__ import annotations

import dataclasses

from . import _planar as P
from . import viapoint_goal
from .base import Target, Task

SWITCH_ITERATION = 20
VIA, GOAL = viapoint_goal.TASK.targets  # the same via-point and goal as viapoint_goal


@dataclasses.dataclass(frozen=True)
class SwitchTask(Task):
    """A task whose targets become `targets_after` from search iteration `switch_iteration` on."""

    switch_iteration: int = SWITCH_ITERATION
    targets_after: tuple[Target, ...] = ()

    def at_iteration(self, iteration: int) -> Task:
        if iteration < self.switch_iteration:
            return self
        # The task after the switch is of the class this one switches (Task, or e.g. PandaTask for
        # a class PandaSwitchTask(SwitchTask, PandaTask)), with that class's fields.
        after = next(c for c in type(self).__mro__ if issubclass(c, Task) and not issubclass(c, SwitchTask))
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(after)}
        return after(**(fields | {"name": f"{self.name}@after", "targets": self.targets_after}))


def switch_task(switch_iteration: int, name: str | None = None) -> SwitchTask:
    """The via-point task whose goal appears at search iteration `switch_iteration`; named
    viapoint_switch<iteration> unless `name` is given."""
    return P.planar_task(
        name or f"viapoint_switch{switch_iteration}",
        f"viapoint, then from iteration {switch_iteration} on a goal at the end too (viapoint_goal's reward)",
        targets=(VIA,),
        cls=SwitchTask,
        switch_iteration=switch_iteration,
        targets_after=(VIA, GOAL),
    )


TASK = switch_task(SWITCH_ITERATION, name="viapoint_switch")  # the first one; its results predate the others
TASK50 = switch_task(50)
TASK100 = switch_task(100)
TASK200 = switch_task(200)
