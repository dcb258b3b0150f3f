"""The task suite and its registry (installed as `mjx_mips.tasks`).

    from mjx_mips.tasks import get_task, task_names, make_brax_env
    task = get_task("viapoint")          # a Task (frozen dataclass), which implements TaskSpec

The registry is the explicit tuple below, as in `brax.envs` and MuJoCo Playground's suites:
adding a task = a module tasks/<name>.py defining `TASK`, its line in `_SUITE`, and for a
physics task tasks/assets/<file>.xml (tasks/README.md). Tasks defined elsewhere (any object that
implements `mjx_mips.task.TaskSpec`) are added with `register(task)`.
"""
from __future__ import annotations

from mjx_mips.task import TaskSpec, missing_members

from . import (hole, hole_insert, multi_viapoint, panda_push, panda_reach, panda_switch, reach7, synthetic, viapoint,
               viapoint_goal, viapoint_switch)
from .base import Target, Task

__all__ = ["Task", "TaskSpec", "Target", "get_task", "task_names", "register", "switch_iteration", "make_brax_env"]

_SUITE = (  # the registry: one entry per task module
    viapoint.TASK,
    viapoint_goal.TASK,
    viapoint_switch.TASK,
    viapoint_switch.TASK50,
    viapoint_switch.TASK100,
    viapoint_switch.TASK200,
    multi_viapoint.TASK,
    reach7.TASK,
    hole.TASK,
    hole_insert.TASK,
    panda_reach.TASK,
    panda_switch.TASK100,
    panda_push.TASK,
    synthetic.TASK,
)

_REGISTRY: dict[str, TaskSpec] = {}


def register(task: TaskSpec) -> TaskSpec:
    """Add a task (any TaskSpec) under task.name, which must be new. Returns the task."""
    missing = missing_members(task)
    if missing:
        raise TypeError(f"register() takes a TaskSpec (mjx_mips.task), got a {type(task).__name__} without {', '.join(missing)}")
    old = _REGISTRY.get(task.name)
    if old is not None and old != task:
        raise ValueError(f"a different task named {task.name!r} is registered already")
    _REGISTRY[task.name] = task
    return task


for _task in _SUITE:
    register(_task)


def task_names() -> list[str]:
    """Names of all registered tasks, sorted."""
    return sorted(_REGISTRY)


def get_task(name: str) -> TaskSpec:
    """The task registered as `name`. Raises ConfigError (key "task") naming the valid tasks otherwise."""
    from mjx_mips.validation import ConfigError

    try:
        return _REGISTRY[name]
    except (KeyError, TypeError):
        raise ConfigError("task", name, f"choose one of {', '.join(task_names())}") from None


def switch_iteration(name: str) -> int | None:
    """The search iteration from which task `name`'s targets change (a switch task, e.g.
    viapoint_switch100: 100); None for a task whose targets stay, or a name not registered."""
    task = _REGISTRY.get(name)
    return getattr(task, "switch_iteration", None)


def make_brax_env(name: str, **kwargs):
    """A Brax PipelineEnv (backend mjx) of the physics task `name`; see tasks/brax_env.py."""
    from .brax_env import TaskEnv

    return TaskEnv(get_task(name), **kwargs)
