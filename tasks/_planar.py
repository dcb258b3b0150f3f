"""Shared settings of the planar 5-link arm tasks (assets/planar5.xml). Not a task itself.

The arm lies in the horizontal plane, hinges about z, five 0.2 m links (reach 1.0 m), base at
the origin, so every end-effector position has z = 0. Rest posture: the arm curled to the left,
end effector at (0.59, 0.61, 0).
"""
XML = "planar5.xml"
JOINTS = ("j1", "j2", "j3", "j4", "j5")
REST = (0.0, 0.4, 0.4, 0.4, 0.4)
HORIZON = 100  # records: a 1.98 s movement at 50 Hz control
CONTROL_DT = 0.02
SUBSTEPS = 2  # physics timestep 0.01 s
N_BASIS = 10
INIT_STD = 0.3  # rad, every weight: joint-space std of the trajectory ~0.2 rad
ACCEL_WEIGHT = 1e-5  # effort ~0.01 (reward units = m) for an initial sample


def planar_task(name: str, description: str, targets, cls=None, **extra) -> "Task":
    """A task of the planar 5-link arm with these settings; only its targets differ.
    cls: a Task subclass to build (default Task), extra: its own fields."""
    from .base import Task

    return (cls or Task)(
        name=name,
        description=description,
        horizon=HORIZON,
        control_dt=CONTROL_DT,
        substeps=SUBSTEPS,
        n_basis=N_BASIS,
        joints=JOINTS,
        rest=REST,
        init_std=INIT_STD,
        targets=tuple(targets),
        xml=XML,
        accel_weight=ACCEL_WEIGHT,
        **extra,
    )
