"""The task suite without physics: registry, task definitions, MJCF options, rewards, success,
and the synthetic data set of the paper's Fig. 1. Nothing here compiles an MJX step."""
import dataclasses
import importlib
import math
import pathlib

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from mjx_mips import tasks
from mjx_mips import backend
from mjx_mips.promp import ProMP, least_squares_weights, mean_trajectory, trajectories
from mjx_mips.rollout import check_model, make_rollout
from mjx_mips.tasks import Target, get_task, task_names
from mjx_mips.tasks.synthetic import VIA, sample_dataset

REQUIRED = {"synthetic", "viapoint", "viapoint_goal", "multi_viapoint", "reach7", "hole", "hole_insert"}
PHYSICS = sorted(n for n in task_names() if get_task(n).physics)


# ---- registry ---------------------------------------------------------------------------------
def test_registry_has_the_suite():
    names = task_names()
    assert REQUIRED <= set(names)
    assert names == sorted(names)
    for n in names:
        assert get_task(n).name == n


def test_unknown_task_names_the_valid_ones():
    with pytest.raises(ValueError) as e:
        get_task("no_such_task")
    for n in REQUIRED:
        assert n in str(e.value)


def test_register_rejects_a_different_task_under_a_taken_name():
    t = get_task("viapoint")
    assert tasks.register(t) is t  # the same task again is fine
    with pytest.raises(ValueError, match="registered already"):
        tasks.register(dataclasses.replace(t, horizon=50))
    with pytest.raises(TypeError):
        tasks.register("viapoint")


def test_register_adds_an_out_of_tree_task():
    t = dataclasses.replace(get_task("viapoint"), name="test_only_viapoint_copy")
    tasks.register(t)
    assert get_task("test_only_viapoint_copy") is t
    tasks._REGISTRY.pop("test_only_viapoint_copy")


def test_every_task_module_is_in_the_registry():
    folder = pathlib.Path(tasks.__file__).parent
    for path in sorted(folder.glob("[!_]*.py")):
        module = importlib.import_module(f"mjx_mips.tasks.{path.stem}")
        task = getattr(module, "TASK", None)
        if task is not None:
            assert get_task(task.name) is task, f"{path.name} defines TASK but is not in tasks/__init__.py's _SUITE"


def test_register_takes_any_taskspec_and_names_what_an_object_lacks():
    class Minimal:  # not a tasks.Task: every TaskSpec member, delegated to viapoint
        def __init__(self, inner):
            self._inner = inner
            self.name = "test_only_minimal"

        def __getattr__(self, member):
            return getattr(self._inner, member)

    t = Minimal(get_task("viapoint"))
    assert tasks.register(t) is t
    assert get_task("test_only_minimal") is t
    tasks._REGISTRY.pop("test_only_minimal")
    with pytest.raises(TypeError, match="without .*horizon"):
        tasks.register(object())


def test_the_package_installs_no_top_level_tasks_or_sweeps(tmp_path):
    """The folders install inside mjx_mips (pyproject's package-dir), not as top-level packages
    that would collide with another project's `tasks`."""
    import importlib.util
    import os
    import subprocess
    import sys

    assert tasks.__name__ == "mjx_mips.tasks"
    code = "import importlib.util as u; print(u.find_spec('tasks') is None and u.find_spec('sweeps') is None)"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}  # what is installed, not a source checkout on the path
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, env=env, check=True)
    assert out.stdout.strip() == "True"
    assert importlib.util.find_spec("mjx_mips.sweeps.run") is not None


def test_readme_documents_every_task():
    readme = (pathlib.Path(tasks.__file__).parent / "README.md").read_text()
    for n in task_names():
        assert f"`{n}`" in readme, f"tasks/README.md has no row for {n}"


# ---- task definitions -------------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(REQUIRED))
def test_task_is_static_and_consistent(name):
    t = get_task(name)
    hash(t)  # usable as a jit static argument / cache key
    with pytest.raises(dataclasses.FrozenInstanceError):
        t.horizon = 3
    assert t.n_weights == t.n_dims * t.n_basis
    assert math.isclose(t.duration, (t.horizon - 1) * t.control_dt)
    assert all(0 <= i < t.horizon for i in t.target_indices)
    doc = importlib.import_module(f"mjx_mips.tasks.{name}").__doc__
    assert t.description and "T = " in doc and "Success" in doc and "Reward" in doc


@pytest.mark.parametrize("name", sorted(REQUIRED))
def test_init_promp_shapes_and_mean(name):
    t = get_task(name)
    pm = t.init_promp()
    assert isinstance(pm, ProMP)
    M, T, F = t.n_weights, t.horizon, t.n_basis
    assert pm.mu_w.shape == (M,) and pm.Sigma_w.shape == (M, M)
    assert pm.phi.shape == (T, F) and pm.dphi.shape == (T, F)
    assert np.all(np.linalg.eigvalsh(np.asarray(pm.Sigma_w, np.float64)) > 0)
    pos, vel = mean_trajectory(pm)
    if name != "synthetic":  # the mean trajectory is the rest posture, at rest
        np.testing.assert_allclose(pos, np.broadcast_to(t.rest, pos.shape), atol=1e-5)
        np.testing.assert_allclose(vel, 0.0, atol=1e-4)


def test_horizon_override_moves_target_records():
    t = dataclasses.replace(get_task("multi_viapoint"), horizon=21)
    assert t.target_indices == (5, 10, 15)
    assert t.init_promp().phi.shape == (21, t.n_basis)


def test_invalid_task_definitions_raise():
    t = get_task("viapoint")
    with pytest.raises(ValueError, match="horizon"):
        dataclasses.replace(t, horizon=1)
    with pytest.raises(ValueError, match="rest"):
        dataclasses.replace(t, rest=(0.0,))
    with pytest.raises(ValueError, match="phase"):
        Target("bad", 1.5, (0.0, 0.0, 0.0))


# ---- MJCF options -----------------------------------------------------------------------------
@pytest.mark.parametrize("name", PHYSICS)
def test_model_matches_task_and_mjx_options(name):
    t = get_task(name)
    m = t.load_model()
    layout = check_model(t, m)  # raises on a mismatch
    assert len(layout.qpos_adr) == t.n_dims == m.nu
    assert math.isclose(m.opt.timestep, t.control_dt / t.substeps)
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    contacts_on = not (m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    if t.contact_weight > 0 or m.npair > 0:  # the contact tasks: contacts on, explicit pairs only
        assert contacts_on and m.npair > 0
        assert not np.any(m.geom_contype[:, None] & m.geom_conaffinity[None, :])  # no dynamic pairs
    else:  # every other task needs no contacts: off, so MJX never runs collision detection
        assert not contacts_on
        if not np.any(m.jnt_limited):  # the capsule arms: no constraint rows at all, MJX skips the solver
            assert d.nefc == 0
        else:  # the Panda's joint limits are its only constraint rows
            assert np.all(d.efc_type == mujoco.mjtConstraint.mjCNSTR_LIMIT_JOINT)


# ---- rewards and success (pure functions on hand-built outputs) ------------------------------
def _ee_through(t, points_at_targets, T=None):
    """An ee trajectory [T, 3] that sits at points_at_targets[j] at target j's record."""
    T = T or t.horizon
    ee = np.zeros((T, 3), np.float32)
    for i, p in zip(t.target_indices, points_at_targets):
        ee[i] = p
    return jnp.asarray(ee)


@pytest.mark.parametrize("name", sorted(REQUIRED - {"synthetic"}))
def test_hitting_the_targets_scores_best(name):
    t = get_task(name)
    exact = np.array([tg.point for tg in t.targets])
    miss = exact + np.array([0.03, -0.04, 0.0])  # 5 cm off every target
    ee = jnp.stack([_ee_through(t, exact), _ee_through(t, miss)])
    qvel = jnp.zeros((2, t.horizon, t.n_dims))
    r = t.rewards(ee, qvel)
    assert r.shape == (2, t.horizon)
    R = r.sum(-1)
    np.testing.assert_allclose(R[0], 0.0, atol=1e-6)
    np.testing.assert_allclose(R[1], -0.05 * sum(tg.weight for tg in t.targets), rtol=1e-5)
    # per-timestep rewards live at the target records only
    others = np.setdiff1d(np.arange(t.horizon), t.target_indices)
    assert np.all(np.asarray(r[1, others]) == 0.0)
    np.testing.assert_array_equal(t.success(ee), [True, False])
    np.testing.assert_allclose(t.target_errors(ee)[1], 0.05, rtol=1e-5)
    score = t.score(ee, qvel, jnp.zeros(ee.shape[:-1]))
    np.testing.assert_array_equal(score.rewards, r)
    np.testing.assert_array_equal(score.target_error, t.target_errors(ee))
    np.testing.assert_array_equal(score.success, [True, False])


def test_success_threshold_is_inclusive_per_target():
    t = get_task("viapoint_goal")
    via, goal = (np.array(tg.point) for tg in t.targets)
    ok = _ee_through(t, [via + [0.0099, 0, 0], goal])
    bad = _ee_through(t, [via, goal + [0, 0.0101, 0]])
    np.testing.assert_array_equal(t.success(jnp.stack([ok, bad])), [True, False])


def test_effort_and_contact_terms():
    t = get_task("hole")
    goal = np.array(t.targets[0].point)
    ee = jnp.broadcast_to(_ee_through(t, [goal]), (3, t.horizon, 3))
    v = np.zeros((3, t.horizon, t.n_dims), np.float32)
    v[1, 10:, 0] = 1.0  # one jump of 1 rad/s at record 10: a = 50 rad/s^2 there
    pen = np.zeros((3, t.horizon), np.float32)
    pen[2, 40:45] = 0.002
    r = t.rewards(ee, jnp.asarray(v), jnp.asarray(pen))
    R = np.asarray(r.sum(-1))
    assert R[0] == pytest.approx(0.0, abs=1e-6)
    assert R[1] == pytest.approx(-t.accel_weight * t.control_dt * (1.0 / t.control_dt) ** 2, rel=1e-5)
    assert R[2] == pytest.approx(-t.contact_weight * 0.010, rel=1e-5)
    assert np.asarray(r[1, 10]) < 0 and np.all(np.asarray(r[1, 11:]) == 0)
    # success needs penetration <= max_penetration
    pen_ok = np.where(pen > 0, 0.0009, 0.0).astype(np.float32)
    np.testing.assert_array_equal(t.success(ee, jnp.asarray(pen)), [True, True, False])
    np.testing.assert_array_equal(t.success(ee, jnp.asarray(pen_ok)), [True, True, True])


def test_step_reward_equals_rewards_at_a_traced_index():
    t = get_task("multi_viapoint")
    key = jax.random.PRNGKey(0)
    ee = jax.random.uniform(key, (t.horizon, 3))
    v = jax.random.normal(jax.random.fold_in(key, 1), (t.horizon, t.n_dims))
    r = t.rewards(ee, v)
    acc = jnp.diff(v, axis=0, prepend=v[:1]) / t.control_dt
    step = jax.jit(lambda i: t.step_reward(i, ee[i], acc[i], 0.0))
    for i in (0, 3, *t.target_indices, t.horizon - 1):
        np.testing.assert_allclose(step(i), r[i], rtol=1e-6)


# ---- the synthetic task (paper Fig. 1) --------------------------------------------------------
def test_synthetic_dataset_shape_reward_and_variance_profile():
    Y, R = sample_dataset(jax.random.PRNGKey(0), 2000)
    assert Y.shape == (2000, 100, 1) and R.shape == (2000,)
    t_via = get_task("synthetic").target_indices[0]
    np.testing.assert_allclose(R, -np.abs(Y[:, t_via, 0] - VIA), rtol=1e-6)
    std = np.asarray(Y[..., 0].std(0))
    assert std[t_via] > 0.2 and std[-1] > 0.2  # high variance at the via-point and the end
    assert std[20] < 0.05 and std[75] < 0.05  # low elsewhere
    # the reward is informative about y at the via-point and not about the end point
    corr = lambda a, b: abs(np.corrcoef(np.asarray(a), np.asarray(b))[0, 1])
    assert corr(Y[:, t_via, 0], R) > 0.3 and corr(Y[:, -1, 0], R) < 0.1
    Y2, _ = sample_dataset(jax.random.PRNGKey(0), 2000)
    np.testing.assert_array_equal(Y, Y2)


def test_synthetic_rollout_is_the_trajectory_and_scores_like_the_dataset():
    t = get_task("synthetic")
    Y, R = sample_dataset(jax.random.PRNGKey(1), 64)
    phi, _ = t.basis()
    W = least_squares_weights(Y, phi)
    ro = backend.jit(make_rollout(t))(W)
    np.testing.assert_allclose(ro.q_des, trajectories(W, phi), atol=1e-6)
    np.testing.assert_array_equal(ro.q, ro.q_des)
    np.testing.assert_array_equal(ro.ee[..., 0], ro.q_des[..., 0])
    assert np.all(np.asarray(ro.ee[..., 1:]) == 0)
    # least squares with 20 basis functions reproduces y(t_via) up to the data's white noise
    # (std 5 mm) and a little smoothing, so the returns match the data set's rewards within 4 sigma
    np.testing.assert_allclose(ro.returns, R, atol=2e-2)
    assert np.all(np.asarray(ro.finite))


def test_synthetic_init_promp_resembles_the_dataset():
    t = get_task("synthetic")
    pm = t.init_promp()
    pos, _ = mean_trajectory(pm)
    Y, _ = sample_dataset(jax.random.PRNGKey(5), 4000)
    np.testing.assert_allclose(pos[:, 0], Y[..., 0].mean(0), atol=0.03)


def test_viapoint_switch_scores_the_goal_from_its_switch_iteration_on():
    import dataclasses as dc

    from mjx_mips.methods import make_method
    from mjx_mips.search import iteration_key, make_search

    t = dc.replace(get_task("viapoint_switch"), horizon=12, switch_iteration=2)
    goal = get_task("viapoint_goal")
    assert t.at_iteration(1) is t and t.at_iteration(2).targets == goal.targets
    search = make_search(t, make_method("mi_em", 8, t.n_weights))
    state = search.init()
    W, before, _, _ = search.rollout_phase(state, iteration_key(jax.random.PRNGKey(0), 1), 1)
    _, after, _, _ = search.rollout_phase(state, iteration_key(jax.random.PRNGKey(0), 1), 2)
    assert before.target_error.shape == (8, 1) and after.target_error.shape == (8, 2)
    np.testing.assert_array_equal(before.q, after.q)  # the same samples and physics, scored twice
    # after the switch the goal's distance counts: returns drop by exactly that distance
    np.testing.assert_allclose(np.asarray(after.returns), np.asarray(before.returns - after.target_error[:, 1]), rtol=1e-5, atol=1e-6)
