"""The simulation skips what a model cannot use, decided from the model alone (mjx_mips.unused_physics):
the collision pipeline without any possible contact, the constraint pipeline without any possible
constraint row; the physics stays the model's own; a profile of a step shows what runs."""
import mujoco
import numpy as np
import pytest

from mjx_mips import unused_physics
from mjx_mips.tasks import get_task

CONTACT, CONSTRAINT = int(mujoco.mjtDisableBit.mjDSBL_CONTACT), int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)

ARM = """<mujoco><option timestep="0.01" integrator="implicitfast" {option}/>
  <worldbody>{world}
    <body name="a"><joint name="j1" axis="0 0 1" {limits}/><geom type="capsule" fromto="0 0 0 .3 0 0" size=".03" {collide}/>
      <body name="b" pos=".3 0 0"><joint name="j2" axis="0 0 1" {limits}/><geom type="capsule" fromto="0 0 0 .3 0 0" size=".03" {collide}/>
        <geom name="welded" type="sphere" pos=".3 0 0" size=".02" {collide}/></body></body></worldbody>
  {extra}
  <actuator><position joint="j1" kp="50" kv="5"/><position joint="j2" kp="20" kv="2"/></actuator></mujoco>"""
OFF = 'contype="0" conaffinity="0"'
# (name, the model's pieces, contacts possible, constraint rows possible): a reach with joint limits
# and no contacts (the Panda reach's kind), a push with contacts (a box on a plane), colliding
# links, an equality constraint alone, nothing to constrain
MODELS = [
    ("limits", dict(limits='range="-1 1" limited="true"', collide=OFF), False, True),
    ("push", dict(world='<geom type="plane" size="1 1 .1"/><body name="box" pos=".5 .2 .05"><freejoint/>'
                        '<geom type="box" size=".05 .05 .05"/></body>', collide=OFF), True, True),
    # a parent and its child: MuJoCo filters the pair (filterparent), the check counts it (it errs on the side of simulating)
    ("parent and child", dict(collide='contype="1" conaffinity="1"'), True, True),
    ("equality", dict(collide=OFF, extra='<equality><joint joint1="j1" joint2="j2"/></equality>'), False, True),
    ("free", dict(collide=OFF), False, False),
]


def _model(pieces: dict):
    fields = {"option": "", "world": "", "limits": "", "collide": "", "extra": ""} | pieces
    return mujoco.MjModel.from_xml_string(ARM.format(**fields))


@pytest.mark.parametrize("name, pieces, contacts, rows", MODELS, ids=[m[0] for m in MODELS])
def test_what_a_model_can_use_decides_its_flags(name, pieces, contacts, rows):
    m = _model(pieces)
    assert unused_physics.contacts_possible(m) == contacts and unused_physics.constraint_rows_possible(m) == rows
    before = int(m.opt.disableflags)
    lean = unused_physics.lean(m)
    assert int(m.opt.disableflags) == before  # the model itself is left as it is
    assert bool(lean.opt.disableflags & CONTACT) == (not contacts) and bool(lean.opt.disableflags & CONSTRAINT) == (not rows)


def test_geoms_of_one_weld_body_never_collide():
    """Two colliding geoms on one body (and a world geom with world-fixed ones) are no contact."""
    m = mujoco.MjModel.from_xml_string("""<mujoco><worldbody><geom type="plane" size="1 1 .1"/><geom type="sphere" size=".1"/>
      <body><joint type="hinge"/><geom type="sphere" size=".1"/><geom type="box" size=".1 .1 .1" pos=".3 0 0"/></body>
      </worldbody></mujoco>""")
    assert unused_physics.contacts_possible(m)  # the body's geoms against the world's
    m.geom_contype[:2] = 0
    m.geom_conaffinity[:2] = 0
    assert not unused_physics.contacts_possible(m)  # the body's two geoms alone: one body


def test_the_suites_arms_skip_both_pipelines_and_the_slot_tasks_neither():
    for name in ("viapoint", "reach7"):
        lean = unused_physics.lean(get_task(name).load_model())
        assert lean.opt.disableflags & CONTACT and lean.opt.disableflags & CONSTRAINT, name
    for name in ("hole", "hole_insert"):
        m = get_task(name).load_model()
        assert unused_physics.lean(m).opt.disableflags == m.opt.disableflags, name


@pytest.mark.parametrize("name, pieces", [(m[0], m[1]) for m in MODELS])
def test_the_flags_change_no_physics(name, pieces):
    """MuJoCo C steps the lean model exactly as the model: what a flag skips was empty."""
    m = _model(pieces)
    lean = unused_physics.lean(m)
    rng = np.random.default_rng(0)
    a, b = mujoco.MjData(m), mujoco.MjData(lean)
    for d in (a, b):
        d.qpos[:2] = [0.9, -0.9]  # near the limits, and the arm over the box
    for _ in range(200):
        a.ctrl[:] = b.ctrl[:] = rng.uniform(-2, 2, m.nu)
        mujoco.mj_step(m, a)
        mujoco.mj_step(lean, b)
    assert np.array_equal(a.qpos, b.qpos) and np.array_equal(a.qvel, b.qvel)
    assert a.ncon == b.ncon and a.nefc == b.nefc


def test_a_step_profile_shows_the_solver_where_rows_exist_and_not_where_none_can():
    """analysis.benchmarks.step_profile: every operation's time given to an MJX stage (shares sum
    to one); viapoint runs neither collision nor the solver, hole_insert both."""
    from mjx_mips.analysis.benchmarks import step_profile

    for name, runs in (("viapoint", False), ("hole_insert", True)):
        r = step_profile(get_task(name), 4, steps=2)
        assert r["us_per_world_step"] > 0 and abs(sum(r["shares"].values()) - 1) < 1e-9, r
        assert r["shares"].get("kinematics", 0) > 0, r
        assert (r["shares"].get("solve", 0) > 0) == runs and (r["shares"].get("collision", 0) > 0) == runs, (name, r)
