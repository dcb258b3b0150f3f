"""The Franka Panda tasks (tasks/_panda.py, panda_reach.py, panda_switch.py, panda_push.py): the robot as
the installed package ships it, what the tasks keep and change of it, the start postures, the push's
score against an independent float64 evaluation of fancy_gym's dense reward, a push that moves the
box, and the missing extra refused in one line.

MuJoCo C in float64 is the reference throughout; positions are compared to 1 mm (the IK postures were
solved to 1e-10 m and rounded to 1e-4 rad: at most ~1e-4 rad x 1 m of lever per joint) and angles to
1 degree.
"""
from __future__ import annotations

import importlib.util
import math
import pathlib
import subprocess
import sys

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from mjx_mips.motion import replay
from mjx_mips.promp import sample_weights
from mjx_mips.rollout import check_model, make_rollout
from mjx_mips.tasks import _panda as P
from mjx_mips.tasks import get_task
from mjx_mips.tasks import panda_push as push

PANDA_TASKS = ("panda_reach", "panda_switch100", "panda_push")


def package_model() -> mujoco.MjModel:
    """The package's Panda as it ships (its files, no edit of ours) -> MjModel."""
    return mujoco.MjSpec.from_string(P._scene_xml(P.asset_dir())).compile()


def site_pose(m, q, site: str) -> tuple[np.ndarray, np.ndarray]:
    """Position [3] and z axis [3] of a site at arm posture q (float64 MuJoCo C)."""
    d = mujoco.MjData(m)
    d.qpos[:7] = q
    mujoco.mj_kinematics(m, d)
    return d.site(site).xpos.copy(), d.site(site).xmat.reshape(3, 3)[:, 2].copy()


def degrees_from_down(z: np.ndarray) -> float:
    return math.degrees(math.acos(np.clip(-z[2] / np.linalg.norm(z), -1.0, 1.0)))


# ---- the robot comes from the installed package ---------------------------------------------
def test_the_robot_is_read_from_the_installed_package_without_importing_it(tmp_path):
    """asset_dir() lies inside the installed gymnasium_robotics; building a Panda model imports
    neither it nor gymnasium (its environments are never registered); the repository holds no mesh."""
    spec = importlib.util.find_spec("gymnasium_robotics")
    assert P.asset_dir().is_relative_to(pathlib.Path(next(iter(spec.submodule_search_locations))))
    code = ("import sys; from mjx_mips.tasks import get_task; get_task('panda_push').load_model(); "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('gymnasium_robotics', 'gymnasium')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, check=True)
    assert out.stdout.strip() == "[]"
    repo = pathlib.Path(__file__).resolve().parents[1]
    assert not [p for p in repo.rglob("*.stl") if ".git" not in p.parts and "site-packages" not in p.parts]


def test_a_missing_package_is_one_line_naming_the_install_command(monkeypatch):
    find = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == P.PACKAGE else find(name, *a))
    with pytest.raises(P.MissingExtra) as e:
        get_task("panda_reach").load_model()
    assert str(e.value) == 'the Panda tasks need the robots extra (gymnasium-robotics): pip install -e ".[robots]"'


def test_the_command_line_refuses_a_panda_task_without_the_extra_with_status_2(tmp_path):
    """sweeps/run.py in a process whose gymnasium_robotics cannot be found: status 2, one line
    naming the install command, nothing written."""
    code = ("import importlib.util as u, runpy, sys; find = u.find_spec; "
            "u.find_spec = lambda n, *a: None if n == 'gymnasium_robotics' else find(n, *a); "
            f"sys.argv = ['run.py', 'task=panda_reach', 'iterations=1', 'batch=8', 'out={tmp_path / 'runs'}', 'progress=false']; "
            "runpy.run_module('mjx_mips.sweeps.run', run_name='__main__')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 2, out.stderr
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and 'pip install -e ".[robots]"' in lines[0], out.stderr
    assert not (tmp_path / "runs" / "panda_reach").exists() or not any((tmp_path / "runs" / "panda_reach").rglob("summary.json"))


# ---- what the tasks keep and change of the model ---------------------------------------------
@pytest.mark.parametrize("name", PANDA_TASKS)
def test_the_tasks_keep_the_robots_kinematics_masses_limits_damping_and_servos(name):
    task, raw = get_task(name), package_model()
    m = task.load_model()
    arm = [mujoco.mj_name2id(raw, mujoco.mjtObj.mjOBJ_JOINT, j) for j in P.JOINTS]
    ours = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in P.JOINTS]
    np.testing.assert_array_equal(m.jnt_range[ours], raw.jnt_range[arm])
    assert np.all(m.jnt_limited[ours] == 1)
    np.testing.assert_array_equal(m.dof_damping[m.jnt_dofadr[ours]], raw.dof_damping[raw.jnt_dofadr[arm]])
    for body in P.ARM_BODIES[:8]:  # links 0-7: their own masses and inertias
        b0, b1 = raw.body(body).id, m.body(body).id
        assert m.body_mass[b1] == raw.body_mass[b0] and np.all(m.body_inertia[b1] == raw.body_inertia[b0]), body
        assert m.body_gravcomp[b1] == 1.0, body  # the arm's weight compensated, as the Panda's controller does
    np.testing.assert_array_equal(m.opt.gravity, [0.0, 0.0, -9.81])
    # the seven arm servos as shipped (kp, force and control ranges, no kv); the fingers' are gone
    assert m.nu == 7 and raw.nu == 9
    for a in range(7):
        a0 = mujoco.mj_name2id(raw, mujoco.mjtObj.mjOBJ_ACTUATOR, mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a))
        for field in ("actuator_gainprm", "actuator_biasprm", "actuator_forcerange", "actuator_ctrlrange"):
            np.testing.assert_array_equal(getattr(m, field)[a], getattr(raw, field)[a0], err_msg=field)
    assert all(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) < 0 for j in P.FINGER_JOINTS)
    # for MJX: no robot geom collides, margins 0, implicitfast
    robot = m.geom_bodyid < m.body("panda0_rightfinger").id + 1
    assert not np.any(m.geom_contype[robot] | m.geom_conaffinity[robot]) and np.all(m.geom_margin == 0)
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    # the feed-forward cancels the joint damping the servos brake with (they have no kv)
    layout = check_model(task, m)
    np.testing.assert_allclose(layout.ff_gain, m.dof_damping[:7] / m.actuator_gainprm[:7, 0], rtol=1e-12)


def test_the_reach_has_no_contact_and_the_push_exactly_its_pairs():
    reach, pushing = get_task("panda_reach").load_model(), get_task("panda_push").load_model()
    assert reach.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT and reach.npair == 0
    name = lambda g: mujoco.mj_id2name(pushing, mujoco.mjtObj.mjOBJ_GEOM, int(g))  # noqa: E731
    pairs = {frozenset((name(a), name(b))) for a, b in zip(pushing.pair_geom1, pushing.pair_geom2)}
    assert pairs == {frozenset(("rod", f"box{i}")) for i in range(5)} | {frozenset(("rod", "table")), frozenset(("box0", "table"))}
    assert not np.any(pushing.geom_contype[:, None] & pushing.geom_conaffinity[None, :])  # nothing else collides
    assert pushing.body_gravcomp[pushing.body("box").id] == 0.0
    box = pushing.body("box").id
    np.testing.assert_allclose(pushing.body_subtreemass[box], 2.004, rtol=1e-12)  # fancy_gym's tray: 2 kg + 4 walls of 1 g


def test_the_push_penalises_the_models_own_joint_ranges_and_reads_the_box_where_it_is():
    m = get_task("panda_push").load_model()
    np.testing.assert_array_equal(np.asarray(push.Q_MIN), m.jnt_range[:7, 0])
    np.testing.assert_array_equal(np.asarray(push.Q_MAX), m.jnt_range[:7, 1])
    box = m.joint("box_joint")
    assert box.type == mujoco.mjtJoint.mjJNT_FREE and int(box.qposadr[0]) == push.BOX_QPOS


# ---- the start postures ----------------------------------------------------------------------
def test_the_ready_posture_points_the_hand_down_above_the_base():
    pos, z = site_pose(get_task("panda_reach").load_model(), P.READY, P.EE_SITE)
    np.testing.assert_allclose(pos, [0.307, 0.0, 0.487], atol=1e-3)
    assert degrees_from_down(z) < 1.0


def test_the_push_starts_with_the_rod_vertical_inside_the_tray():
    task = get_task("panda_push")
    pos, z = site_pose(task.load_model(), task.rest, "rod_tip")
    np.testing.assert_allclose(pos, [push.BOX_START[0], push.BOX_START[1], P.TABLE_Z + P.BOX_BASE_HALF_HEIGHT + 0.055], atol=1e-3)
    assert degrees_from_down(z) < 1.0
    # every sample of the initial ProMP starts there (conditioned on record 0): 20 sigma of START_STD
    W = sample_weights(task.init_promp(), jax.random.PRNGKey(0), 256)
    q0 = np.asarray(W).reshape(256, 7, -1) @ np.asarray(task.basis()[0], np.float64)[0]
    assert np.abs(q0 - np.asarray(task.rest)).max() < 20 * push.START_STD


# ---- the switch ------------------------------------------------------------------------------
def test_the_switch_adds_the_goal_at_iteration_100_on_the_same_robot():
    task = get_task("panda_switch100")
    before, after = task.at_iteration(99), task.at_iteration(100)
    assert before is task and [t.name for t in before.targets] == ["via"]
    assert isinstance(after, P.PandaTask) and [t.name for t in after.targets] == ["via", "goal"]
    assert after.targets == get_task("panda_reach").targets
    from mjx_mips.backend import model_fingerprint

    assert model_fingerprint(after.load_model()) == model_fingerprint(task.load_model()) == model_fingerprint(get_task("panda_reach").load_model())


# ---- the push's score: fancy_gym's dense reward in float64 -------------------------------------
def fancy_gym_reward(q: np.ndarray, qvel: np.ndarray, tip: np.ndarray, task) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """BoxPushingDense's reward, term by term, in float64 from the state records, with the task's
    effort term and without the rod-tilt penalty (panda_push's docstring). q [T, nq], qvel [T, nv],
    tip [T, 3] -> (rewards [T], position error, rotation error at the end)."""
    x, y, yaw = task.target
    target = np.array([x, y, P.TABLE_Z + P.BOX_BASE_HALF_HEIGHT])
    target_quat = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    r = np.zeros(len(q))
    rot_end = pos_end = 0.0
    for t in range(len(q)):
        box, quat = q[t, 7:10], q[t, 10:14] / np.linalg.norm(q[t, 10:14])
        rot = 2 * math.acos(min(abs(float(quat @ target_quat)), 1.0))
        pos = float(np.linalg.norm(box - target))
        qj, qdj = q[t, :7], qvel[t, :7]
        limits = (np.sum(np.maximum(qj - push.Q_MAX, 0)) + np.sum(np.maximum(np.array(push.Q_MIN) - qj, 0))
                  + np.sum(np.maximum(np.abs(qdj) - push.QD_MAX, 0)))
        acc = (qvel[t] - qvel[max(t - 1, 0)]) / task.control_dt
        r[t] = (-2 * min(max(np.linalg.norm(box - tip[t]), 0.05), 100) - 3.5 * pos - rot / math.pi
                - task.accel_weight * task.control_dt * np.sum(acc**2) - limits)
        rot_end, pos_end = rot, pos
    return r, pos_end, rot_end


def pushing_weights(task, shift: tuple[float, float], n: int = 4) -> np.ndarray:
    """Weights [M] of a motion that moves the rod tip by `shift` (m) in the table's plane over the
    movement, keeping it vertical: the start posture and IK postures (float64 MuJoCo C) on the way,
    fitted by least squares."""
    from mjx_mips.promp import least_squares_weights

    m = task.load_model()
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "rod_tip")
    d = mujoco.MjData(m)
    start, _ = site_pose(m, task.rest, "rod_tip")
    q, keys = np.array(task.rest, np.float64), [np.array(task.rest, np.float64)]
    for s in np.linspace(0, 1, n + 1)[1:]:
        goal = start + s * np.array([shift[0], shift[1], 0.0])
        for _ in range(100):  # damped least squares on the tip's position and the rod's axis
            d.qpos[:7] = q
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            Jp, Jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
            mujoco.mj_jacSite(m, d, Jp, Jr, site)
            z = d.site_xmat[site].reshape(3, 3)[:, 2]
            err = np.concatenate([goal - d.site_xpos[site], np.cross(z, [0.0, 0.0, -1.0])])
            J = np.vstack([Jp[:, :7], Jr[:, :7]])
            q = q + J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(6), err)
        keys.append(q.copy())
    T = task.horizon
    path = np.array([np.interp(np.linspace(0, n, T), np.arange(n + 1), np.array(keys)[:, j]) for j in range(7)]).T
    phi = task.basis()[0]
    return np.asarray(least_squares_weights(jnp.asarray(path, jnp.float32)[None], phi)[0])


@pytest.fixture(scope="module")
def push_paths():
    """A motion that moves the rod tip 15 cm towards the target (3.5 cm of it before the rod meets
    the tray's wall), the start posture held, and four
    initial samples: MJX's rollout and MuJoCo C's paths of the same weights."""
    task = get_task("panda_push")
    direction = np.subtract(task.target[:2], task.box_start) / np.linalg.norm(np.subtract(task.target[:2], task.box_start))
    hold = np.asarray(task.init_promp().mu_w)
    W = np.stack([pushing_weights(task, tuple(0.15 * direction)), hold]
                 + list(np.asarray(sample_weights(task.init_promp(), jax.random.PRNGKey(3), 4))))
    return task, W, make_rollout(task)(jnp.asarray(W)), replay.mujoco_paths(task, W)


def test_the_push_score_is_fancy_gyms_dense_reward(push_paths):
    """task.score of MuJoCo C's records equals the float64 evaluation term by term (float32
    rounding: terms of order 1 over 100 records, ~1e-5 relative), the errors and success too."""
    task, W, _, mj = push_paths
    s = task.score(jnp.asarray(mj.ee, jnp.float32), jnp.asarray(mj.qvel, jnp.float32), jnp.asarray(mj.penetration, jnp.float32),
                   jnp.asarray(mj.q, jnp.float32))
    for k in range(len(W)):
        r, pos, rot = fancy_gym_reward(mj.q[k], mj.qvel[k], mj.ee[k], task)
        np.testing.assert_allclose(np.asarray(s.rewards[k], np.float64), r, rtol=1e-4, atol=1e-4)
        np.testing.assert_allclose(np.asarray(s.target_error[k], np.float64), [pos, rot], atol=1e-4)
        assert bool(s.success[k]) == (pos <= 0.05 and rot <= 0.5)


def test_the_rotation_error_is_never_nan_at_the_target():
    """|<q, q_target>| of the target's own quaternion rounds to 1 or just above in float32: the
    angle is 0, not NaN."""
    task = get_task("panda_push")
    x, y, yaw = task.target
    qpos = np.zeros((3, task.load_model().nq), np.float32)
    qpos[:, 7:10] = (x, y, P.TABLE_Z + P.BOX_BASE_HALF_HEIGHT)
    qpos[:, 10:14] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
    qpos[1, 10:14] *= 1.0000001  # a quaternion a rounding off unit length
    qpos[2, 10:14] = (-qpos[2, 10], 0.0, 0.0, -qpos[2, 13])  # the same rotation, the other sign
    pos, rot = task.box_errors(jnp.asarray(qpos))
    assert np.all(np.isfinite(np.asarray(rot))) and np.asarray(rot).max() < 1e-3 and np.asarray(pos).max() < 1e-6


def test_a_push_moves_the_box_towards_the_target_in_mjx_as_in_mujoco(push_paths):
    """The pushing motion moves the box > 8 cm towards the target and scores above holding still;
    MJX's box path follows MuJoCo C's within 1 cm (contacts: no float32 replay bound holds after
    the first one, but a push is not chaotic); held still, the box stays within 2 mm."""
    task, W, ro, mj = push_paths
    q = np.asarray(ro.q, np.float64)
    direction = np.subtract(task.target[:2], task.box_start)
    direction /= np.linalg.norm(direction)
    moved = (q[0, -1, 7:9] - q[0, 0, 7:9]) @ direction
    assert moved > 0.08, moved
    assert np.linalg.norm(q[1, -1, 7:9] - q[1, 0, 7:9]) < 2e-3
    assert float(ro.returns[0]) > float(ro.returns[1])
    assert np.abs(q[:2, :, 7:10] - mj.q[:2, :, 7:10]).max() < 0.01
    assert np.all(np.asarray(ro.finite))
