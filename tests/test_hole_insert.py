"""The hole_insert task's physics and reward, against geometry computed here in NumPy.

What the task's design relies on (tasks/hole_insert.py, results/hole_insert.md):
1. the start posture is at the slot's mouth, on its axis: a straight joint path from it to a slot
   posture (found here by inverse kinematics) enters without contact and succeeds;
2. the penalty measures real depth: the rollout's penetration is the overlap of the capsules of
   links 4-5 and the walls, computed here from the recorded joint angles;
3. the penalty is continuous in the weights: it grows from zero where the geometry says contact
   begins, never exceeds the overlap that the commanded posture would have, and a small weight
   change near the wall changes the reward by no more than the bound derived below.

One MJX program (K = 8 worlds, the hole_insert model) serves every rollout here.
"""
import functools
import math

import jax.numpy as jnp
import numpy as np

from mjx_mips.promp import least_squares_weights
from mjx_mips.rollout import make_rollout
from mjx_mips.tasks import get_task

K = 8
LINK, R_LINK, R_WALL = 0.2, 0.02, 0.03  # hole_insert.xml / planar5.xml: link length, capsule radii (m)
WALLS = {  # wall capsule axes (x, y), from hole_insert.xml
    "wall_left": ((0.55, 0.085), (0.90, 0.085)),
    "wall_right": ((0.55, -0.085), (0.90, -0.085)),
    "wall_back": ((0.92, -0.085), (0.92, 0.085)),
}
PAIRS = [(3, "wall_left"), (3, "wall_right"), (4, "wall_left"), (4, "wall_right"), (4, "wall_back")]  # link index 3 = link4
# Distance from joint d to the farthest point of link 5 (its tip plus the capsule radius): how far
# a point of links 4-5 moves, at most, per rad of joint d.
LEVER = np.array([5, 4, 3, 2, 1]) * LINK + R_LINK
TILTS = (0.0, 0.10, 0.15, 0.20, 0.25, 0.30, 0.40, 0.60)  # rad of joint 5 held at the end


# ---- planar geometry, independent of MuJoCo -----------------------------------------------------
def joint_points(q):
    """Positions [6, 2] of the base, the four inner joints and the tip for hinge angles q [5]."""
    a = np.cumsum(q)
    steps = LINK * np.stack([np.cos(a), np.sin(a)], -1)
    return np.concatenate([np.zeros((1, 2)), np.cumsum(steps, 0)])


def _point_segment(p, a, b):
    ab = b - a
    t = np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0.0, 1.0)
    return float(np.linalg.norm(p - (a + t * ab)))


def segment_distance(a, b, c, d):
    """Shortest distance between segments ab and cd in the plane."""
    cross = lambda u, v: u[0] * v[1] - u[1] * v[0]
    den = cross(b - a, d - c)
    if abs(den) > 1e-12:
        t, u = cross(c - a, d - c) / den, cross(c - a, b - a) / den
        if 0.0 <= t <= 1.0 and 0.0 <= u <= 1.0:
            return 0.0
    return min(_point_segment(a, c, d), _point_segment(b, c, d), _point_segment(c, a, b), _point_segment(d, a, b))


def gaps(q):
    """Surface gap (m, negative = overlap) of each colliding pair at angles q [5]."""
    p = joint_points(np.asarray(q, np.float64))
    return np.array([segment_distance(p[i], p[i + 1], *map(np.array, WALLS[w])) - R_LINK - R_WALL for i, w in PAIRS])


def overlap(q):
    """Summed capsule overlap (m) of links 4-5 with the walls: what MJX's contacts should report."""
    return float(np.sum(np.maximum(-gaps(q), 0.0)))


def slot_posture(x_tip, link3_angle=-0.764):
    """Links 4-5 on the slot's axis (y = 0) ending at (x_tip, 0), link 3 at link3_angle, links 1-2
    by two-link inverse kinematics (elbow to the left)."""
    p3 = np.array([x_tip - 2 * LINK, 0.0])
    p2 = p3 - LINK * np.array([math.cos(link3_angle), math.sin(link3_angle)])
    q2 = -math.acos((p2 @ p2 - 2 * LINK**2) / (2 * LINK**2))
    q1 = math.atan2(p2[1], p2[0]) - math.atan2(LINK * math.sin(q2), LINK + LINK * math.cos(q2))
    q3 = link3_angle - q1 - q2
    return np.array([q1, q2, q3, -link3_angle, 0.0])


def min_jerk(s):
    s = np.clip(s, 0.0, 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5


# ---- the rollouts ---------------------------------------------------------------------------------
@functools.lru_cache(maxsize=None)
def rollout_fn():
    return make_rollout(get_task("hole_insert"))


def insertion_path(task, goal):
    """[T, 5]: from the task's start posture straight (in joint space) to the slot posture over
    records 0-79, then held."""
    z = np.linspace(0.0, 1.0, task.horizon)
    rest = np.array(task.rest)
    return rest + (slot_posture(goal[0]) - rest) * min_jerk(z / 0.8)[:, None]


@functools.lru_cache(maxsize=None)
def tilt_rollouts():
    """The insertion path with joint 5 turned towards the upper wall by s rad (ramped in over
    records 81-91, then held), s = TILTS."""
    t = get_task("hole_insert")
    z = np.linspace(0.0, 1.0, t.horizon)
    base = insertion_path(t, t.targets[0].point)
    ramp = min_jerk((z - 0.82) / 0.1)
    Y = np.stack([base + np.outer(ramp, [0, 0, 0, 0, s]) for s in TILTS])
    W = least_squares_weights(jnp.asarray(Y, jnp.float32), t.basis()[0])
    return W, rollout_fn()(W)


def test_the_start_is_at_the_mouth_and_the_straight_way_in_succeeds():
    t = get_task("hole_insert")
    goal = np.array(t.targets[0].point)
    q_slot = slot_posture(goal[0])
    np.testing.assert_allclose(joint_points(q_slot)[-1], goal[:2], atol=1e-12)
    assert np.all(gaps(q_slot) > 0.03)  # 3.5 cm of play, less float rounding
    # the desired path keeps >= 1 cm between links 4-5 and every wall
    path = insertion_path(t, goal)
    assert min(gaps(q).min() for q in path) > 0.01
    _, ro = tilt_rollouts()
    assert float(np.max(ro.penetration[0])) == 0.0
    assert float(ro.target_error[0, 0]) < 0.01 and bool(ro.success[0])
    # the start posture: the tip at the slot's mouth, on its axis, with the whole play
    rest = np.array(t.rest)
    np.testing.assert_allclose(joint_points(rest)[-1], (0.55, 0.0), atol=1e-3)
    assert gaps(rest).min() > 0.034


def test_penetration_is_the_capsule_overlap_of_the_simulated_states():
    """The rollout's penetration at record t + 1 is the largest summed contact depth over the two
    substeps of that control interval, read at each substep's start: the first starts at the
    recorded state q[t], so pen[t + 1] >= overlap(q[t]). The second starts one physics step
    (dt = 0.01 s) later, when no point of links 4-5 has moved more than sum_d LEVER_d |qdot_d| dt,
    and the summed overlap of the (at most two) pairs in contact by no more than twice that:
    pen[t + 1] <= overlap(q[t]) + 2 sum_d LEVER_d max(|qdot_d[t]|, |qdot_d[t + 1]|) dt, the
    velocities at the two records bounding those within the step (the arm is servo-damped, so
    they change monotonically within one step to within that factor of 2). 1e-5 m covers float32."""
    t = get_task("hole_insert")
    _, ro = tilt_rollouts()
    q, v, pen = (np.asarray(x, np.float64) for x in (ro.q, ro.qvel, ro.penetration))
    dt = t.timestep
    for k in range(K):
        for i in range(t.horizon - 1):
            geo = overlap(q[k, i, :5])
            slack = 2 * LEVER @ np.maximum(np.abs(v[k, i, :5]), np.abs(v[k, i + 1, :5])) * dt
            assert geo - 1e-5 <= pen[k, i + 1] <= geo + slack + 1e-5, (TILTS[k], i, geo, pen[k, i + 1], slack)
    assert np.all(pen[:, 0] == 0.0)


def test_the_penalty_grows_from_zero_where_the_geometry_says_contact_begins():
    """Turning joint 5 by s lifts link 5's tip by 0.2 sin s; it touches the upper wall once that
    exceeds the play, 0.055 - 0.02 = 0.035 m: s0 = asin(0.175). The servo tracks joint 5 to within
    its measured error e (recorded q against q_des over the held records), so no contact for
    s < s0 - e and contact for s > s0 + e. The wall only pushes the link back out, so the settled
    depth never exceeds the overlap of the commanded posture (0 at s0): the penalty is continuous
    at the onset. The reward falls monotonically with s."""
    t = get_task("hole_insert")
    s0 = math.asin((0.085 - R_WALL - R_LINK) / LINK)
    _, ro = tilt_rollouts()
    q, qd, pen = (np.asarray(x, np.float64) for x in (ro.q[..., :5], ro.q_des, ro.penetration))
    held = slice(92, t.horizon)
    for k, s in enumerate(TILTS):
        e = float(np.abs(q[k, held, 4] - qd[k, held, 4]).max())
        commanded = max(overlap(x) for x in qd[k, held])
        depth = float(pen[k, held].max())
        if s < s0 - e:
            assert depth == 0.0 and commanded == 0.0, s
        if s > s0 + e:
            assert depth > 0.0, s
        assert depth <= commanded + 1e-5, (s, depth, commanded)
    R = np.asarray(ro.returns, np.float64)
    assert np.all(np.diff(R) < 0), R


def test_a_small_weight_change_near_the_wall_changes_the_reward_a_little():
    """Around the motion that ends pressed against the wall (TILTS[4], in contact over its last
    ~10 records), change the weights by eps in 7 random directions u (||u|| = 1): eps = 1e-5
    (three of them), 1e-4 (two) and 1e-3 (two).

    The desired angles change by |phi_t . du_d| <= eps per joint (each basis row is >= 0 and sums
    to 1, so ||phi_t|| <= 1). The servos are critically damped (planar5.xml: kv ~ 2 sqrt(kp M)),
    so their response to a command change does not overshoot it, and a wall only holds a link
    back; G = 2 allows for the coupling through the arm's inertia: |dq_d,t| <= G eps (checked).
    Then no point of the arm moves more than m = G eps sum_d LEVER_d: the distance to the goal
    changes by at most m, and each record's penetration (the larger of two substeps' summed
    overlaps, each 1-Lipschitz in the positions of the links in contact) by at most n_p m, n_p the
    pairs within reach of contact, on each of the n_c records in or next to contact (counted).
    The effort term changes by at most a dt sum_t (2 |acc_t| + |dacc_t|) |dacc_t| (measured dacc).
    So |dR| <= B = m (1 + c n_p n_c) + effort: about 380 eps here (n_p = 1, n_c = 12), below 0.01
    at eps = 1e-5, whereas the old task's reward jumped by 0.05-0.5 for eps = 1e-3 (measured: |dR|
    about 1.3 eps at every eps, |dq| about 0.26 eps)."""
    t = get_task("hole_insert")
    W0, ro0 = tilt_rollouts()
    w0 = np.asarray(W0[4], np.float64)
    rng = np.random.default_rng(0)
    U = rng.standard_normal((K - 1, w0.size))
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    eps = np.array([1e-5, 1e-5, 1e-5, 1e-4, 1e-4, 1e-3, 1e-3])
    G = 2.0
    W = jnp.asarray(np.concatenate([w0[None], w0 + eps[:, None] * U]), jnp.float32)
    ro = rollout_fn()(W)
    q, v, R = np.asarray(ro.q[..., :5], np.float64), np.asarray(ro.qvel, np.float64), np.asarray(ro.returns, np.float64)
    pen = np.asarray(ro.penetration, np.float64)
    np.testing.assert_allclose(R[0], float(ro0.returns[4]), rtol=0, atol=1e-6)  # the same motion
    near = np.convolve((pen > 0).any(0), np.ones(3), mode="same") > 0  # in contact, or next to it
    n_c = int(near.sum())
    n_p = max(int(np.sum(gaps(x) < 0.005)) for x in q[0])
    assert 5 <= n_c <= 30 and 1 <= n_p <= 2, (n_c, n_p)
    acc = np.diff(v, axis=1, prepend=v[:, :1]) / t.control_dt
    for k in range(1, K):
        assert np.abs(q[k] - q[0]).max() <= G * eps[k - 1], (k, np.abs(q[k] - q[0]).max())
        m = G * eps[k - 1] * LEVER.sum()
        dacc = np.linalg.norm(acc[k] - acc[0], axis=-1)
        effort = t.accel_weight * t.control_dt * np.sum((2 * np.linalg.norm(acc[0], axis=-1) + dacc) * dacc)
        B = m * (1 + t.contact_weight * n_p * n_c) + effort
        assert abs(R[k] - R[0]) <= B, (k, R[k] - R[0], B)
        if eps[k - 1] <= 1e-5:
            assert B < 0.01
