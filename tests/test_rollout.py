"""The batched MJX rollout engine: shapes, agreement with plain MuJoCo, determinism, input
checks, chunking, divergence flags, and reachable success with hand-built trajectories.

Compile budget: every rollout here uses the task's own horizon and K = 8, and outside a jit
`make_rollout`'s physics is one jitted computation keyed by the model, so the three planar
via-point tasks share one compilation, and every test of an arm reuses it.
"""
import dataclasses
import functools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from _builders import K, rollout_fn, through_targets
from mjx_mips.promp import least_squares_weights, sample_weights
from mjx_mips.backend import compiler_options
from mjx_mips.rollout import Rollout, check_model, controls, make_rollout, rollout
from mjx_mips.tasks import get_task, task_names


@functools.lru_cache(maxsize=None)
def initial_samples(name, seed=0):
    t = get_task(name)
    return sample_weights(t.init_promp(), jax.random.PRNGKey(seed), K)


@functools.lru_cache(maxsize=None)
def initial_rollout(name):
    return rollout_fn(name)(initial_samples(name))


def mujoco_rollout(task, W):
    """Float64 oracle: the same controls through mujoco.mj_step. -> (q [K, T, nq], ee [K, T, 3])."""
    m = task.load_model()
    lay = check_model(task, m)
    phi, dphi = (np.asarray(x, np.float64) for x in task.basis())
    Wd = np.asarray(W, np.float64).reshape(W.shape[0], task.n_dims, task.n_basis)
    Q, E = [], []
    for w in Wd:
        q_des, qd_des = w @ phi.T, w @ dphi.T  # [D, T]
        u = (q_des + np.asarray(lay.ff_gain)[:, None] * qd_des)[list(lay.act_dim)].T  # [T, nu]
        d = mujoco.MjData(m)
        d.qpos[list(lay.qpos_adr)] = q_des[:, 0]
        q, ee = [], []
        for t in range(task.horizon):
            if t > 0:
                d.ctrl[:] = u[t]
                for _ in range(task.substeps):
                    mujoco.mj_step(m, d)
            mujoco.mj_kinematics(m, d)
            q.append(d.qpos.copy())
            ee.append(d.site_xpos[lay.site].copy())
        Q.append(q)
        E.append(ee)
    return np.array(Q), np.array(E)


# ---- every task -------------------------------------------------------------------------------
@pytest.mark.parametrize("name", task_names())
def test_every_task_rolls_out_with_finite_outputs(name):
    t = get_task(name)
    ro = initial_rollout(name)
    assert isinstance(ro, Rollout)
    T, D = t.horizon, t.n_dims
    J = 2 if name == "panda_push" else len(t.targets)  # the push's errors: the box's position and rotation
    nq, nv = (t.load_model().nq, t.load_model().nv) if t.physics else (D, D)
    shapes = dict(q=(K, T, nq), q_joints=(K, T, D), qvel=(K, T, nv), ee=(K, T, 3), q_des=(K, T, D),
                  qd_des=(K, T, D), penetration=(K, T), rewards=(K, T), returns=(K,),
                  target_error=(K, J), success=(K,), finite=(K,))
    for field, shape in shapes.items():
        x = getattr(ro, field)
        assert x.shape == shape, field
        assert np.all(np.isfinite(np.asarray(x, np.float64))), field
    for field in ("q", "qvel", "ee", "q_des", "rewards", "returns"):
        assert getattr(ro, field).dtype == jnp.float32, field
    assert ro.success.dtype == jnp.bool_ and ro.finite.dtype == jnp.bool_
    assert np.all(np.asarray(ro.finite))
    np.testing.assert_allclose(ro.returns, ro.rewards.sum(-1), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(ro.q_joints[:, 0], ro.q_des[:, 0], atol=1e-6)  # starts on q_des[0]
    if t.physics:
        assert np.all(np.asarray(ro.qvel[:, 0]) == 0)  # at rest
    np.testing.assert_allclose(ro.target_error, t.score(ro.ee, ro.qvel, ro.penetration, ro.q).target_error, atol=1e-6)
    if not t.physics or t.load_model().npair == 0:  # no contact pairs, no penetration
        assert np.all(np.asarray(ro.penetration) == 0)


# ---- MJX against MuJoCo -----------------------------------------------------------------------
# Without contacts both run the same integrator on the same model, MJX in float32 and MuJoCo in
# float64: on 2 CPU cores the largest difference over the 100 records is ~1e-7 rad (planar arm)
# and ~6e-7 rad (7-DoF), rounding only. 1e-4 rad / 1e-4 m leaves room for other CPUs and
# summation orders while catching any modelling difference (a wrong control, timestep or
# record offset shows up at 1e-2 and above).
@pytest.mark.parametrize("name", ["viapoint", "reach7", "panda_reach"])
def test_mjx_matches_mujoco_without_contacts(name):
    t = get_task(name)
    ro = initial_rollout(name)
    q, ee = mujoco_rollout(t, initial_samples(name))
    np.testing.assert_allclose(ro.q, q, rtol=0, atol=1e-4)
    np.testing.assert_allclose(ro.ee, ee, rtol=0, atol=1e-4)


def hole_paths(offsets):
    """Joint paths [len(offsets), T, D] from rest straight towards a slot posture, turned by
    `offset` rad: they run into the walls (contacts) in different ways."""
    t = get_task("hole")
    rest = np.array(t.rest)
    q_in = np.array([np.pi / 3, -2 * np.pi / 3, np.pi / 3, 0.0, 0.0])
    s = np.linspace(0.0, 1.0, t.horizon)
    s = (10 * s**3 - 15 * s**4 + 6 * s**5)[:, None]
    return np.stack([rest + (q_in + np.array([o, 0, 0, o, -o]) - rest) * s for o in offsets])


# With contacts MJX and MuJoCo share the model but not every solver detail (line search,
# stopping rule), and a contact that activates one substep earlier in one of them shifts the
# response: measured differences on these trajectories are up to ~7e-4 rad. A trajectory that
# *starts* deep inside a wall differs by ~1 rad for a few records (both eject the arm, in
# different ways), which is why the hole task's rest posture keeps the initial samples clear.
def test_mjx_matches_mujoco_with_contacts():
    t = get_task("hole")
    phi, _ = t.basis()
    W = least_squares_weights(jnp.asarray(hole_paths([0.0, 0.05, 0.1, 0.15, -0.05, -0.1, -0.15, 0.2]), jnp.float32), phi)
    ro = rollout_fn("hole")(W)
    assert np.sum(np.asarray(ro.penetration).max(1) > 0) >= 6  # most of them touch the walls
    q, _ = mujoco_rollout(t, W)
    np.testing.assert_allclose(ro.q, q, rtol=0, atol=1e-2)


# ---- determinism and input checks -------------------------------------------------------------
def test_same_key_same_result():
    name = "viapoint"
    t = get_task(name)
    W1 = sample_weights(t.init_promp(), jax.random.PRNGKey(0), K)
    np.testing.assert_array_equal(W1, initial_samples(name))
    a, b = rollout_fn(name)(W1), initial_rollout(name)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("shape", [(K, 49), (K, 51), (50,), (K, 5, 10), (0, 50)])
def test_wrong_weight_shape_raises(shape):
    with pytest.raises(ValueError, match=r"expected \[K, M\].*M = D \* F = 5 \* 10 = 50"):
        rollout_fn("viapoint")(jnp.zeros(shape))


def test_model_that_does_not_match_the_task_raises(tmp_path):
    t = get_task("viapoint")
    with pytest.raises(ValueError, match="5 actuators but the task controls D = 4"):
        make_rollout(dataclasses.replace(t, joints=t.joints[:4], rest=t.rest[:4]))
    with pytest.raises(ValueError, match="no end-effector site 'tip'"):
        make_rollout(dataclasses.replace(t, ee_site="tip"))
    with pytest.raises(ValueError, match="no joint 'elbow'"):
        make_rollout(dataclasses.replace(t, joints=("j1", "j2", "elbow", "j4", "j5")))
    with pytest.raises(ValueError, match="does not exist"):
        make_rollout(dataclasses.replace(t, xml="no_such_model.xml"))
    motor = t.xml_path.read_text().replace('<position name="j5" joint="j5" kp="8" kv="0.5"/>', '<motor name="j5" joint="j5"/>')
    (tmp_path / "motor.xml").write_text(motor)
    with pytest.raises(ValueError, match="'j5' is not a position servo"):
        make_rollout(dataclasses.replace(t, xml=str(tmp_path / "motor.xml")))


def test_joint_order_is_the_task_s_not_the_model_s():
    """Listing the joints in another order permutes the ProMP dimensions, not the actuators."""
    t = get_task("viapoint")
    perm = [2, 0, 4, 1, 3]
    rev = dataclasses.replace(t, joints=tuple(t.joints[i] for i in perm), rest=tuple(t.rest[i] for i in perm))
    a, b = check_model(t, t.load_model()), check_model(rev, rev.load_model())
    assert b.qpos_adr == tuple(a.qpos_adr[i] for i in perm)
    q_des = jax.random.normal(jax.random.PRNGKey(0), (3, t.n_dims))
    qd_des = jax.random.normal(jax.random.PRNGKey(1), (3, t.n_dims))
    # the same physical targets in either order give the same actuator controls
    np.testing.assert_allclose(controls(q_des[:, perm], qd_des[:, perm], b), controls(q_des, qd_des, a), rtol=1e-6)


# ---- chunking and jit -------------------------------------------------------------------------
@pytest.mark.slow  # the fast tier: test_chunking_without_physics
def test_chunked_rollout_equals_unchunked_under_jit():
    # chunk 3 for K = 8: padded to 9 with copies of the last row, 3 chunks, padding dropped
    chunked = jax.jit(make_rollout(get_task("viapoint"), chunk_size=3), compiler_options=compiler_options())
    a, b = chunked(initial_samples("viapoint")), initial_rollout("viapoint")
    for field, x, y in zip(Rollout._fields, a, b):
        assert x.shape == y.shape, field
        np.testing.assert_allclose(np.asarray(x, np.float64), np.asarray(y, np.float64), atol=1e-5, err_msg=field)


@pytest.mark.parametrize("k,chunk", [(8, 3), (8, 8), (8, 16), (1, 4), (17, 4)])
def test_chunking_without_physics(k, chunk):
    t = get_task("synthetic")
    W = sample_weights(t.init_promp(), jax.random.PRNGKey(3), k)
    a = jax.jit(make_rollout(t, chunk_size=chunk), compiler_options=compiler_options())(W)
    b = rollout(t, W)
    for field, x, y in zip(Rollout._fields, a, b):
        np.testing.assert_allclose(np.asarray(x, np.float64), np.asarray(y, np.float64), atol=1e-6, err_msg=field)
    with pytest.raises(ValueError, match="chunk_size"):
        make_rollout(t, chunk_size=0)


# ---- divergence -------------------------------------------------------------------------------
def test_diverging_samples_are_flagged_and_do_not_touch_the_others():
    W = initial_samples("viapoint")
    bad = W.at[3].set(1e8)  # 1e8 rad targets: the servo forces overflow, the state turns NaN
    ro, ref = rollout_fn("viapoint")(bad), initial_rollout("viapoint")
    expect = np.ones(K, bool)
    expect[3] = False
    np.testing.assert_array_equal(ro.finite, expect)
    assert not np.all(np.isfinite(np.asarray(ro.q[3])))
    good = expect
    for field in ("q", "qvel", "ee", "rewards", "returns", "success"):
        np.testing.assert_array_equal(np.asarray(getattr(ro, field))[good], np.asarray(getattr(ref, field))[good], err_msg=field)


def test_a_finite_state_whose_score_overflows_is_flagged_too():
    """q and qvel finite but the effort term beyond float32 (|qdd| ~ 1e21, squared ~ 1e42 > 3.4e38):
    the return is -inf, so the sample counts as diverged, not as a number that ranks."""
    W = initial_samples("synthetic")
    bad = W.at[3].set(1e18 * (-1.0) ** jnp.arange(W.shape[1]))  # alternating: a wildly bending path
    ro, ref = rollout_fn("synthetic")(bad), initial_rollout("synthetic")
    assert np.all(np.isfinite(np.asarray(ro.q[3]))) and np.all(np.isfinite(np.asarray(ro.qvel[3])))
    acc = np.diff(np.asarray(ro.qvel[3], np.float64), axis=0) / get_task("synthetic").control_dt
    assert np.max(acc**2) > np.finfo(np.float32).max  # float64: the effort term cannot fit float32
    expect = np.ones(K, bool)
    expect[3] = False
    np.testing.assert_array_equal(ro.finite, expect)
    np.testing.assert_array_equal(np.asarray(ro.returns)[expect], np.asarray(ref.returns)[expect])


# ---- reachable success: hand-built trajectories through the targets ---------------------------
@pytest.mark.parametrize("name", ["viapoint", "multi_viapoint", "panda_reach"])
def test_a_trajectory_through_the_targets_succeeds_and_a_miss_does_not(name):
    t = get_task(name)
    hit, miss = through_targets(t), through_targets(t, shift=(0.03, -0.04, 0.0))
    W = jnp.stack([hit, miss] + [initial_samples(name)[i] for i in range(K - 2)])
    ro = rollout_fn(name)(W)
    assert np.asarray(ro.target_error[0]).max() < 0.005  # well inside the 1 cm threshold
    np.testing.assert_allclose(ro.target_error[1], 0.05, atol=0.01)
    assert bool(ro.success[0]) and not bool(ro.success[1])
    assert float(ro.returns[0]) > float(ro.returns[1]) + 0.04
    assert float(ro.returns[0]) > float(jnp.max(ro.returns[2:]))


def test_hole_can_be_entered_without_contact_and_walls_cost_reward():
    """A path that turns the retracted arm down to the slot axis, then slides it in, reaches
    the goal without touching the walls; the straight path runs into the wall."""
    t = get_task("hole")
    phi, _ = t.basis()
    z = np.linspace(0.0, 1.0, t.horizon)
    mj = lambda s: (lambda s: 10 * s**3 - 15 * s**4 + 6 * s**5)(np.clip(s, 0.0, 1.0))

    def slide(x):  # links 3-5 on the slot axis (y = 0), link 3 starting at (x, 0)
        a = np.arccos(x / 0.4)
        return np.array([a, -2 * a, a, 0.0, 0.0])

    rest, B = np.array(t.rest), slide(-0.18)
    A = B + np.array([0.6, 0, 0, 0, 0])

    def path(s):
        if s < 0.35:
            return rest + (A - rest) * mj(s / 0.33)
        if s < 0.6:
            return A + (B - A) * mj((s - 0.35) / 0.23)
        return slide(-0.18 + 0.40 * mj((s - 0.6) / 0.35))

    Y = np.stack([np.array([path(s) for s in z])] + list(hole_paths([0.0] * (K - 1))))
    ro = rollout_fn("hole")(least_squares_weights(jnp.asarray(Y, jnp.float32), phi))
    assert float(ro.penetration[0].max()) == 0.0 and float(ro.target_error[0, 0]) < 0.01
    assert bool(ro.success[0])
    assert float(ro.penetration[1].max()) > 1e-3 and not bool(ro.success[1])
    assert float(ro.returns[0]) > float(ro.returns[1]) + 0.1
