"""The Franka Emika Panda of the Panda tasks, built at run time from an installed package. Not a task.

The robot is gymnasium-robotics' Panda (`gymnasium_robotics/envs/assets/kitchen_franka/
franka_assets/`: chain.xml, the arm's bodies, meshes, masses and inertias, joint ranges and
damping; actuator.xml, its position servos with kp and force ranges; assets.xml, defaults and
meshes), found through the package's import spec without importing the package (which would import
gymnasium and register its environments). Nothing of it is copied into this repository: the scene
is an MJCF string that includes those files by their installed path, edited with mujoco.MjSpec.

What the tasks keep of the model: the kinematics, every body's mass and inertia, the joint ranges
(simulated as MuJoCo joint limits), the joint damping (100 N m s/rad on joints 1-4, 10 on 5-7), the
seven position servos (kp 870 / 120, force ranges +-87 / +-12 N m, control ranges), gravity.
What they change, and why (docs/tasks.md says the same for readers):
- the gripper's two finger joints and their servos are removed (the fingers stay, welded open):
  no task grasps, and every joint costs time in each of the K simulated worlds;
- the arm's weight is compensated (body gravcomp = 1 on the arm), as the Panda's own controller
  does below its joint interface; gravity acts on everything else (the box);
- the robot's geoms collide with nothing (self-collision off, contype = conaffinity = 0) and their
  margins are 0: MJX's JAX implementation has no (capsule, mesh) collision with a margin, and mesh
  collisions are the costliest part of a step; the push task's contacts are explicit pairs of
  primitive geoms (a capsule rod, the box's boxes, the table plane);
- the integrator is implicitfast (the joint damping integrated implicitly), the timestep the
  task's control_dt / substeps, and the solver's iterations the task's (`Task.solver_iterations`).
"""
from __future__ import annotations

import dataclasses
import importlib.util
import math
import pathlib

from .base import Task

PACKAGE = "gymnasium_robotics"
ASSETS = ("envs", "assets", "kitchen_franka", "franka_assets")
SOURCE = "gymnasium_robotics:kitchen_franka/franka_assets"  # a Panda task's `xml`: where its robot comes from
INSTALL = 'pip install -e ".[robots]"'
PREFIX = "robot:panda0_"  # the package's joint names
JOINTS = tuple(f"{PREFIX}joint{i}" for i in range(1, 8))
FINGER_JOINTS = (f"{PREFIX}finger_joint1", f"{PREFIX}finger_joint2")
ARM_BODIES = tuple(f"panda0_link{i}" for i in range(8)) + ("panda0_leftfinger", "panda0_rightfinger")
HAND_BODY = "panda0_link7"  # the flange; the hand sits 0.107 m along its z axis
HAND_OFFSET = 0.107
EE_SITE = "end_effector"  # the package's site between the fingertips, 0.210 m along the flange's z
# The Panda's ready posture, the hand pointing down, end effector at (0.307, 0, 0.487) m. The package's
# joint 6 has its zero where Franka's has pi/2 (so q6 = 0 here), and its range -1.6573 .. 2.1127 is
# Franka's -0.0175 .. 3.7525 less 1.64 rad; the tasks keep the package's.
READY = (0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, 0.0, math.pi / 4)
# The solver's iterations are each task's (Task.solver_iterations: 2 for the reach, whose rows are
# joint limits, 8 for the push's contacts; docs/tasks.md measures both against MuJoCo C's converged
# solve): MJX runs them for every world of a batch whose solve has not converged, so they are what a
# constraint row costs.

# The push scene, in the Panda's base frame (m): the table top at z = -0.02 as in fancy_gym's
# BoxPushing (the robot stands on it), the box a 0.1 m square tray whose walls the rod pushes.
TABLE_Z = -0.02
BOX_HALF = 0.05  # the tray's base: 0.1 x 0.1 x 0.02 m, 2 kg; four walls 9 cm high, 1 g each
BOX_BASE_HALF_HEIGHT = 0.01
ROD_RADIUS = 0.01
ROD_FROM, ROD_TO = -0.075, 0.225  # along the hand's z axis from the hand, as fancy_gym's push rod
ROD_TIP = 0.2  # the rod tip site, from the hand
# MuJoCo's five friction coefficients of a pair (tangential, tangential, torsional, rolling, rolling)
BOX_FRICTION = [0.3, 0.3, 0.005, 0.0001, 0.0001]  # fancy_gym's box, against the rod and the table
ROD_TABLE_FRICTION = [1.0, 1.0, 0.005, 0.0001, 0.0001]  # MuJoCo's default sliding friction


class MissingExtra(ValueError):
    """The package that holds the robot is not installed; one line naming the install command."""


def asset_dir() -> pathlib.Path:
    """The installed folder of the Panda's MJCF files and meshes. MissingExtra if the package or
    the folder is missing. The package is located, not imported."""
    spec = importlib.util.find_spec(PACKAGE)
    if spec is None or not spec.submodule_search_locations:
        raise MissingExtra(f"the Panda tasks need the robots extra (gymnasium-robotics): {INSTALL}")
    folder = pathlib.Path(next(iter(spec.submodule_search_locations))).joinpath(*ASSETS)
    if not (folder / "chain.xml").is_file():
        raise MissingExtra(f"{PACKAGE} at {folder.parent} has no franka_assets/chain.xml: reinstall it with {INSTALL}")
    return folder


def _scene_xml(folder: pathlib.Path) -> str:
    """The package's Panda as one MJCF string, its files included by absolute path (the package's
    assets.xml names its mesh folder relative to a model file; the second compiler element points
    it at the installed folder)."""
    return f"""<mujoco model="panda">
  <include file="{folder / 'assets.xml'}"/>
  <compiler meshdir="{folder / 'meshes'}"/>
  <include file="{folder / 'basic_scene.xml'}"/>
  <worldbody><include file="{folder / 'chain.xml'}"/></worldbody>
  <include file="{folder / 'actuator.xml'}"/>
</mujoco>"""


def arm_spec(timestep: float, iterations: int | None):
    """The Panda as the tasks simulate it (module docstring) -> mujoco.MjSpec, to which a task adds
    its own objects before compiling. iterations: the Newton solver's and its line search's per
    step (None: MuJoCo's defaults)."""
    import mujoco

    spec = mujoco.MjSpec.from_string(_scene_xml(asset_dir()))
    for name in FINGER_JOINTS:
        for act in [a for a in spec.actuators if a.target == name]:
            spec.delete(act)
        spec.delete(spec.joint(name))
    for geom in spec.geoms:  # the floor of basic_scene.xml too: only a task's own pairs collide
        geom.contype, geom.conaffinity, geom.margin = 0, 0, 0.0
    for name in ARM_BODIES:
        spec.body(name).gravcomp = 1.0
    opt = spec.option
    opt.timestep = timestep
    opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    if iterations is not None:
        opt.iterations = opt.ls_iterations = iterations
    return spec


def reach_model(timestep: float, iterations: int | None):
    """The Panda alone, no contacts at all. -> mujoco.MjModel."""
    import mujoco

    spec = arm_spec(timestep, iterations)
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    return spec.compile()


def push_model(timestep: float, box_start: tuple[float, float], target: tuple[float, float, float],
               iterations: int | None):
    """The Panda with a rod in its hand, a table and a box to push. -> mujoco.MjModel.

    box_start: (x, y) of the box's centre (m), yaw 0; target: (x, y, yaw) where it must end, drawn
    as a marker (sites: no contact, no mass). Contacts: the rod (a capsule along the hand's axis,
    its tip `rod_tip` 0.2 m from the hand) against the box's five boxes and the table, and the box's
    base against the table; nothing else touches. Frictions as fancy_gym's box (0.3 on the box).
    """
    import mujoco

    spec = arm_spec(timestep, iterations)
    world = spec.worldbody
    table = world.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1.0, 1.0, 0.01],
                           pos=[0.3, 0.0, TABLE_Z], rgba=[0.8, 0.655, 0.45, 1.0], contype=0, conaffinity=0)
    hand = spec.body(HAND_BODY)
    rod = hand.add_geom(name="rod", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[ROD_RADIUS, 0.0, 0.0],
                        fromto=[0, 0, HAND_OFFSET + ROD_FROM, 0, 0, HAND_OFFSET + ROD_TO], mass=0.0,
                        rgba=[0.2, 0.2, 0.8, 1.0], contype=0, conaffinity=0)
    hand.add_site(name="rod_tip", pos=[0, 0, HAND_OFFSET + ROD_TIP], size=[0.01, 0.01, 0.01])
    box = world.add_body(name="box", pos=[box_start[0], box_start[1], TABLE_Z + BOX_BASE_HALF_HEIGHT])
    box.add_freejoint(name="box_joint")
    walls = _tray(box, mujoco)
    marker = world.add_body(name="target", pos=[target[0], target[1], TABLE_Z + BOX_BASE_HALF_HEIGHT],
                            quat=yaw_quat(target[2]))
    for i, (pos, size) in enumerate(_tray_boxes()):
        marker.add_site(name=f"target{i}", type=mujoco.mjtGeom.mjGEOM_BOX, pos=pos, size=size, rgba=[0.1, 0.9, 0.1, 0.3])
    for g in walls:
        spec.add_pair(geomname1=rod.name, geomname2=g.name, condim=3, friction=BOX_FRICTION)
    spec.add_pair(geomname1=rod.name, geomname2=table.name, condim=3, friction=ROD_TABLE_FRICTION)
    spec.add_pair(geomname1=walls[0].name, geomname2=table.name, condim=3, friction=BOX_FRICTION)
    return spec.compile()


def _tray_boxes() -> list[tuple[list[float], list[float]]]:
    """(pos, half sizes) of the tray's base and four walls in the box's frame (fancy_gym's box)."""
    h, t, wall_h = BOX_HALF, 0.005, 0.045
    z = 0.0485  # the walls' centres above the base's: they stand 3.5 mm above its centre, 9 cm tall
    return [([0, 0, 0], [h, h, BOX_BASE_HALF_HEIGHT]),
            ([h, 0, z], [t, h, wall_h]), ([0, h, z], [h, t, wall_h]),
            ([-h, 0, z], [t, h, wall_h]), ([0, -h, z], [h, t, wall_h])]


def _tray(box, mujoco) -> list:
    """Add the tray's geoms to body `box`; the base first. -> the geoms."""
    masses = [2.0, 0.001, 0.001, 0.001, 0.001]
    return [box.add_geom(name=f"box{i}", type=mujoco.mjtGeom.mjGEOM_BOX, pos=pos, size=size, mass=mass,
                         rgba=[0.9, 0.2, 0.2, 1.0], contype=0, conaffinity=0)
            for i, ((pos, size), mass) in enumerate(zip(_tray_boxes(), masses))]


def yaw_quat(yaw: float) -> list[float]:
    """The unit quaternion (w, x, y, z) of a rotation by yaw (rad) about z."""
    return [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]


@dataclasses.dataclass(frozen=True)
class PandaTask(Task):
    """A task of the Panda (this module's docstring): the model built from the installed package,
    contacts off. `xml` names where the robot comes from (for tables and exports)."""

    def load_model(self):
        """The Panda alone (`reach_model`) at this task's timestep and solver iterations ->
        mujoco.MjModel; MissingExtra (one line naming the install command) without the package."""
        return self._solver_set(reach_model(self.timestep, self.solver_iterations))

    def _solver_set(self, m):
        """m with the task's own line-search iterations, where it sets them (else its Newton
        iterations'). -> m."""
        if self.ls_iterations is not None:
            m.opt.ls_iterations = self.ls_iterations
        return m

    @property
    def xml_path(self) -> pathlib.Path:
        return asset_dir() / "chain.xml"
