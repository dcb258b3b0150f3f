"""panda_switch100: panda_reach's via-point alone until search iteration 100, then its goal too.

The Panda counterpart of viapoint_switch100 (tasks/viapoint_switch.py): until iteration 100 only the
via-point (0.45, 0.20, 0.35) at record 50 is scored and the end of the movement is free; from
iteration 100 on the task is panda_reach (via-point and the goal (0.35, -0.25, 0.25) at record 99).
A search that kept exploring the end while it did not matter has samples near the goal when it
starts to count. Success before the switch: via error <= 1 cm; after: both <= 1 cm. Robot, timing
and initial ProMP as panda_reach.
"""
from __future__ import annotations

import dataclasses

from . import _panda as P
from .panda_reach import GOAL, VIA, panda_reach_task
from .viapoint_switch import SwitchTask


@dataclasses.dataclass(frozen=True)
class PandaSwitchTask(SwitchTask, P.PandaTask):
    """A Panda task whose targets become `targets_after` from `switch_iteration` on (a PandaTask then)."""


def panda_switch_task(switch_iteration: int) -> PandaSwitchTask:
    """panda_reach's via-point, its goal from search iteration `switch_iteration` on."""
    return panda_reach_task(
        f"panda_switch{switch_iteration}",
        f"panda_reach's via-point, then from iteration {switch_iteration} on its goal too",
        targets=(VIA,),
        cls=PandaSwitchTask,
        switch_iteration=switch_iteration,
        targets_after=(VIA, GOAL),
    )


TASK100 = panda_switch_task(100)
