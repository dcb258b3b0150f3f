"""Batched rollouts: K ProMP weight vectors -> K simulated MJX episodes, scored by the task.

    fn = make_rollout(task, chunk_size=None)    # checks the MJCF against the task, once
    ro = fn(W)                                  # W [K, M] -> Rollout; pure, jittable
    ro = rollout(task, W)                       # the same, jitted and cached per task
    fn = make_rollout(task, physics="warp")     # the same episodes simulated by MuJoCo Warp

What one rollout does (all K at once: jax.lax.scan over time of the step jax.vmap-ed over worlds):
1. q_des = Psi^T w [T, D] and qd_des [T, D] (`trajectories` with phi and dphi).
2. The initial state is q = q_des[0] on the controlled joints (the model's qpos0 elsewhere),
   qvel = 0, at record 0.
3. Control step t = 1 .. T-1 holds ctrl = q_des[t] + ((kv + b) / kp) qd_des[t] (the task's
   `velocity_feedforward`; plain q_des[t] without it; b the joint's own damping) for `substeps`
   physics steps, then records the state: record t is the state at time t * control_dt. With a
   position servo (force = kp (ctrl - q) - kv qdot) on a joint damped by b, the feed-forward ctrl
   makes the force exactly the PD law kp (q_des - q) + (kv + b) (qd_des - qdot) (until the
   servo's force or control range clips it).
4. The end effector `ee[t]` is the task's site at record t, exact: `mjx.step` computes the
   kinematics of the state it starts from, so ee[t] is read from the first substep after
   record t (one extra control interval, holding the last control, gives ee[T-1]).
5. `penetration[t]`: the largest summed contact penetration depth (m) over the substeps of
   control step t, read from the contacts each substep detected at its start (0 at record 0
   and in tasks without contacts).
6. rewards [K, T], returns [K], target_error [K, J], success [K] from `task.score`.

The task is read only through `mjx_mips.task.TaskSpec`.

`finite[k]` is False exactly when some recorded qpos or qvel of sample k is not finite (MJX
produces NaN/inf when a simulation blows up) or its return is not (a finite state whose score
overflows float32). The other outputs of such a sample are left as they are (NaN included):
callers mask with `finite`.

Memory: with chunk_size given and K > chunk_size, W is padded (edge rows) to a multiple of
chunk_size, reshaped to [n_chunks, chunk_size, M] and the chunks run one after another with
jax.lax.map, so live simulation memory is that of chunk_size worlds; the padding is dropped.

A task without physics (`task.load_model()` is None) returns the same Rollout with q = q_des,
qvel = qd_des and ee = the first (up to three) dimensions of q_des, zero-padded to 3.

Physics (`physics=`, PHYSICS): "jax", MJX's JAX implementation (`_simulate`, the default), or
"warp", MuJoCo Warp through Warp's JAX FFI (mjx_mips.warp_physics: the same records of the same
states, one call per batch; one device, no sharding). Everything before and after the simulation
is the same program for both.
"""
from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from mjx_mips import backend
from mjx_mips.backend import model_fingerprint
from mjx_mips.numerics import at_precision
from mjx_mips.promp import trajectories
from mjx_mips.task import TaskSpec
from mjx_mips.unused_physics import lean


class Rollout(NamedTuple):
    """Outputs of K rollouts (a pytree). T records, record 0 = initial state.

    q [K, T, nq]: qpos; q_joints [K, T, D]: the controlled joints' positions in ProMP order;
    qvel [K, T, nv]; ee [K, T, 3]: end-effector site (m); q_des, qd_des [K, T, D]: the desired
    trajectory; penetration [K, T] (m); rewards [K, T]; returns [K] = sum_t rewards;
    target_error [K, J]: distance to each task target at its record (m);
    success [K] bool; finite [K] bool (False: the simulated state or the return of that sample blew up).
    """

    q: Array
    q_joints: Array
    qvel: Array
    ee: Array
    q_des: Array
    qd_des: Array
    penetration: Array
    rewards: Array
    returns: Array
    target_error: Array
    success: Array
    finite: Array


class ModelLayout(NamedTuple):
    """Static indices tying a task to its MJCF (hashable; a jit static argument)."""

    qpos_adr: tuple[int, ...]  # [D] qpos address of each controlled joint
    dof_adr: tuple[int, ...]  # [D] dof address of each controlled joint
    act_dim: tuple[int, ...]  # [nu] which ProMP dimension drives actuator a
    ff_gain: tuple[float, ...]  # [D] (kv + joint damping) / kp of each joint's servo (0 without feed-forward)
    site: int  # end-effector site id


def check_model(task: TaskSpec, m) -> ModelLayout:
    """Check that MuJoCo model m can run task, and return the index layout. Raises ValueError.

    Requirements: every task joint exists and is a hinge or slide joint; the ee site exists;
    exactly one actuator per controlled joint (nu == D), each a position servo on that joint
    (fixed gain kp > 0, affine bias (0, -kp, -kv), gear 1, no activation dynamics).
    """
    import mujoco

    def names(objtype, n):
        return [mujoco.mj_id2name(m, objtype, i) for i in range(n)]

    where = f"task {task.name!r}"
    jnt_ids = []
    for j in task.joints:
        i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)
        if i < 0:
            raise ValueError(f"{where}: no joint {j!r}; the model has joints {names(mujoco.mjtObj.mjOBJ_JOINT, m.njnt)}")
        if int(m.jnt_type[i]) not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
            raise ValueError(f"{where}: joint {j!r} is {mujoco.mjtJoint(int(m.jnt_type[i])).name}; only hinge and slide joints can follow a ProMP")
        jnt_ids.append(i)
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, task.ee_site)
    if site < 0:
        raise ValueError(f"{where}: no end-effector site {task.ee_site!r}; the model has sites {names(mujoco.mjtObj.mjOBJ_SITE, m.nsite)}")
    D = len(jnt_ids)
    if m.nu != D:
        raise ValueError(f"{where}: the model has {m.nu} actuators but the task controls D = {D} joints {task.joints}; need exactly one position actuator per controlled joint")
    act_dim, kp, kv = [], np.zeros(D), np.zeros(D)
    for a in range(m.nu):
        aname = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or f"#{a}"
        jid = int(m.actuator_trnid[a, 0])
        if int(m.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_JOINT) or jid not in jnt_ids:
            raise ValueError(f"{where}: actuator {aname!r} does not drive one of the task joints {task.joints}")
        d = jnt_ids.index(jid)
        if d in act_dim:
            raise ValueError(f"{where}: joint {task.joints[d]!r} has more than one actuator")
        g, b = m.actuator_gainprm[a], m.actuator_biasprm[a]
        servo = (
            int(m.actuator_gaintype[a]) == int(mujoco.mjtGain.mjGAIN_FIXED)
            and int(m.actuator_biastype[a]) == int(mujoco.mjtBias.mjBIAS_AFFINE)
            and int(m.actuator_dyntype[a]) == int(mujoco.mjtDyn.mjDYN_NONE)
            and g[0] > 0 and b[0] == 0 and np.isclose(b[1], -g[0]) and b[2] <= 0
            and m.actuator_gear[a, 0] == 1
        )
        if not servo:
            raise ValueError(f"{where}: actuator {aname!r} is not a position servo (<position kp=.. kv=..>, gear 1)")
        act_dim.append(d)
        kp[d], kv[d] = g[0], -b[2]
    # A joint's own damping b (MJCF joint damping) brakes like the servo's kv: the feed-forward
    # cancels both, so the applied force is kp (q_des - q) + (kv + b) (qd_des - qdot).
    damping = np.asarray([m.dof_damping[m.jnt_dofadr[j]] for j in jnt_ids], np.float64)
    ff = (kv + damping) / kp if task.velocity_feedforward else np.zeros(D)
    return ModelLayout(
        qpos_adr=tuple(int(m.jnt_qposadr[i]) for i in jnt_ids),
        dof_adr=tuple(int(m.jnt_dofadr[i]) for i in jnt_ids),
        act_dim=tuple(act_dim),
        ff_gain=tuple(float(x) for x in ff),
        site=int(site),
    )


def contact_penetration(d) -> Array:
    """Summed penetration depth of all detected contacts (m); 0 when the model has none."""
    contact = d._impl.contact  # MJX (JAX impl) keeps contacts on the private impl data
    if contact.dist.size == 0:
        return jnp.zeros((), d.qpos.dtype)
    return jnp.sum(jnp.maximum(-contact.dist, 0.0))


def servo_gains(m) -> tuple[np.ndarray, np.ndarray]:
    """kp, kv [nu] of the position servos check_model accepts (force = kp (ctrl - q) - kv qd), in
    the model's actuator order, float64."""
    return np.asarray(m.actuator_gainprm[:, 0], np.float64), -np.asarray(m.actuator_biasprm[:, 2], np.float64)


def controls(q_des: Array, qd_des: Array, layout: ModelLayout) -> Array:
    """Actuator controls of desired positions/velocities. [..., T, D] -> ctrl [..., T, nu]."""
    u = q_des + jnp.asarray(layout.ff_gain, q_des.dtype) * qd_des
    return u[..., jnp.asarray(layout.act_dim)]


PHYSICS = ("jax", "warp")  # the simulations a rollout can run: MJX's JAX implementation, MuJoCo Warp
_PHYSICS: dict[tuple, object] = {}  # compiled simulations by (physics, model fingerprint, layout, substeps)


def simulation(m, layout: ModelLayout, substeps: int, physics: str = "jax"):
    """The traceable simulation (q0 [K, D], ctrl [K, T, nu]) -> `_simulate`'s outputs (q, v, ee,
    pen) of MjModel m with `physics` (PHYSICS)."""
    if physics == "warp":
        from mjx_mips import warp_physics

        return warp_physics.physics(m, layout, substeps)
    model = backend.mjx().put_model(lean(m))  # the disable flags of what m never uses (mjx_mips.unused_physics)
    return lambda q0, ctrl: _simulate(model, q0, ctrl, layout, substeps)


def shared_physics(m, layout: ModelLayout, substeps: int, physics: str = "jax"):
    """The compiled `simulation` of MjModel m.

    The model is a constant of the program (XLA folds it in: 1.7x faster on the CPU than passing
    it as an argument), and the program is kept by the model's fingerprint, so every task,
    method and search on the same arm, substeps and layout shares one compilation per batch size.
    """
    key = (physics, model_fingerprint(m), layout, substeps)
    if key not in _PHYSICS:
        _PHYSICS[key] = backend.jit(at_precision("physics")(simulation(m, layout, substeps, physics)))
    return _PHYSICS[key]


def _simulate(m, q0: Array, ctrl: Array, layout: ModelLayout, substeps: int):
    """(q0 [K, D], ctrl [K, T, nu]) -> q [K, T, nq], v [K, T, nv], ee [K, T, 3], pen [K, T] of
    mjx.Model m (the module docstring says what each record is).

    The K worlds are vmapped inside the time loops (a scan over control steps of a scan over
    substeps of the vmapped step), not one world's loops vmapped: the same computation (its
    outputs are bitwise those of the other form, checked on every arm and contacts), traced in a
    third of the time, since vmap of a scan batches the scan's traced body again, twice per
    nested scan, to find which of its carries are batched (viapoint, K = 257, 2 CPU cores:
    8.0 s -> 2.4 s; reach7 9.7 -> 2.6 s)."""
    mjx = backend.mjx()
    qadr = jnp.asarray(layout.qpos_adr)

    def start(q0):
        d = mjx.make_data(m)
        return d.replace(qpos=d.qpos.at[qadr].set(q0))

    step = jax.vmap(mjx.step, in_axes=(None, 0))

    def substep(d, _):
        d = step(m, d)
        # site_xpos and contacts were computed for the state at the start of this substep
        return d, (d.site_xpos[:, layout.site], jax.vmap(contact_penetration)(d))

    def control_step(d, u):
        d, (ee, pen) = jax.lax.scan(substep, d.replace(ctrl=u), None, length=substeps)
        return d, (d.qpos, d.qvel, ee[0], jnp.max(pen, axis=0))

    # Interval i (1 .. T-1) runs from record i-1 to record i; its first substep computes the
    # kinematics of record i-1, so ee comes one interval late and one extra interval
    # (holding the last control) yields ee of record T-1. Its end state is dropped. This
    # avoids a separate mjx.kinematics per record (the costliest part to compile).
    d = jax.vmap(start)(q0)
    u = jnp.swapaxes(jnp.concatenate([ctrl[:, 1:], ctrl[:, -1:]], axis=1), 0, 1)  # [T, K, nu]: time first
    _, (q, v, ee, pen) = jax.lax.scan(control_step, d, u)
    q, v, ee, pen = (jnp.swapaxes(x, 0, 1) for x in (q, v, ee, pen))  # [K, T, ...]
    q = jnp.concatenate([d.qpos[:, None], q[:, :-1]], axis=1)
    v = jnp.concatenate([d.qvel[:, None], v[:, :-1]], axis=1)
    pen = jnp.concatenate([jnp.zeros((pen.shape[0], 1), pen.dtype), pen[:, :-1]], axis=1)
    return q, v, ee, pen


def checked_model(task: TaskSpec, physics: str = "jax"):
    """The MjModel a rollout of `task` with `physics` simulates and its layout (`check_model`), or
    (None, None) for a task without physics: loaded from the task, checked against it, and for
    physics "warp" also the packages and what MuJoCo Warp cannot simulate (ConfigError). The
    checks of make_rollout, which a search makes each time even where it reuses a rollout built
    earlier for the same model (mjx_mips.search.shared). Raises ValueError."""
    m = task.load_model()
    if m is None:
        return None, None
    layout = check_model(task, m)
    if physics == "warp":
        from mjx_mips import warp_physics

        warp_physics.check_model(task, m)
    return m, layout


def make_rollout(task: TaskSpec, chunk_size: int | None = None, sharding=None, physics: str = "jax"):
    """A pure, jittable function W [K, M] -> Rollout for `task` (see the module docstring).

    The MJCF is loaded, checked against the task (ValueError on a mismatch) and put on the
    device here, once. chunk_size: run at most this many worlds at a time (None: all K).
    sharding: a NamedSharding of the K axis over devices (mjx_mips.search.batch_sharding), or
    None. With chunks, each chunk is split over the devices (chunk_size must divide evenly), so
    every device works on every chunk instead of the chunks being spread over devices.
    physics: "jax" or "warp" (PHYSICS; warp: one device, so no sharding, and a model MuJoCo Warp
    can simulate: ConfigError naming what is missing, the packages or a feature of the model).
    """
    if chunk_size is not None and int(chunk_size) < 1:
        raise ValueError(f"chunk_size={chunk_size}: must be a positive integer or None")
    if physics not in PHYSICS:
        raise ValueError(f"physics={physics!r}: choose one of {', '.join(PHYSICS)}")
    if physics == "warp" and sharding is not None:
        raise ValueError("physics='warp' runs on one device: sharding needs physics='jax'")
    phi, dphi = task.basis()
    D, F = len(task.joints), phi.shape[-1]
    M = D * F
    mj_model, layout = checked_model(task, physics)

    if mj_model is not None:
        compiled_physics = shared_physics(mj_model, layout, task.substeps, physics)
        traced_physics = simulation(mj_model, layout, task.substeps, physics)
        qpos_adr = jnp.asarray(layout.qpos_adr)

        def prepare(W: Array):
            q_des, qd_des = trajectories(W, phi), trajectories(W, dphi)
            return q_des, qd_des, q_des[:, 0], controls(q_des, qd_des, layout)

        def simulate(q0: Array, ctrl: Array):
            """-> (q, v, ee, pen); inside a caller's trace, inlined with the caller's options."""
            if isinstance(q0, jax.core.Tracer):
                return traced_physics(q0, ctrl)
            return compiled_physics(q0, ctrl)
    else:

        def prepare(W: Array):
            q_des, qd_des = trajectories(W, phi), trajectories(W, dphi)
            return q_des, qd_des, None, None

        simulate = None

    def finish(W: Array, q_des: Array, qd_des: Array, sim) -> Rollout:
        if sim is None:  # no physics: the rollout is the desired trajectory
            q, qj, v = q_des, q_des, qd_des
            ee = jnp.pad(q_des[..., :3], [(0, 0)] * (q_des.ndim - 1) + [(0, max(0, 3 - q_des.shape[-1]))])
            pen = jnp.zeros(q_des.shape[:-1], q_des.dtype)
        else:
            q, v, ee, pen = sim
            qj = q[..., qpos_adr]
        score = task.score(ee, v, pen, q)
        returns = jnp.sum(score.rewards, axis=-1)
        # A finite state can still score beyond float32 (an effort term of a wild path, a contact
        # depth of an exploding simulation): such a sample is as diverged as one whose state is NaN.
        finite = (jnp.all(jnp.isfinite(q), axis=(-2, -1)) & jnp.all(jnp.isfinite(v), axis=(-2, -1))
                  & jnp.isfinite(returns))
        return Rollout(
            q=q, q_joints=qj, qvel=v, ee=ee, q_des=q_des, qd_des=qd_des, penetration=pen,
            rewards=score.rewards, returns=returns,
            target_error=score.target_error, success=score.success, finite=finite,
        )

    def run(W: Array) -> Rollout:
        q_des, qd_des, q0, ctrl = prepare(W)
        return finish(W, q_des, qd_des, None if simulate is None else simulate(q0, ctrl))

    def chunked(W: Array) -> Rollout:
        K = W.shape[0]
        n = -(-K // chunk_size)
        Wp = jnp.pad(W, ((0, n * chunk_size - K), (0, 0)), mode="edge").reshape(n, chunk_size, M)
        if sharding is not None:
            n_dev = sharding.mesh.size
            if chunk_size % n_dev:
                raise ValueError(f"chunk_size={chunk_size} does not split over the {n_dev} devices: use a multiple of {n_dev}")
            spec = jax.sharding.PartitionSpec(None, *sharding.spec)
            Wp = jax.lax.with_sharding_constraint(Wp, jax.sharding.NamedSharding(sharding.mesh, spec))
        out = jax.lax.map(run, Wp)
        return jax.tree.map(lambda x: x.reshape((n * chunk_size,) + x.shape[2:])[:K], out)

    # The rollout runs as three programs: the small ones before and after the simulation are
    # this task's, the simulation (`simulate`, jitted with the model as an argument) is shared by
    # every task, method and search on the same model and shapes. Inside a caller's trace all
    # three are inlined into the caller's program.
    prepare_c, finish_c = jax.jit(at_precision("trajectories")(prepare)), jax.jit(at_precision("trajectories")(finish))
    chunked_c = backend.jit(at_precision("physics")(chunked))

    def fn(W: Array) -> Rollout:
        W = jnp.asarray(W)
        if W.ndim != 2 or W.shape[1] != M or W.shape[0] < 1:
            raise ValueError(
                f"task {task.name!r}: weights have shape {tuple(W.shape)}; expected [K, M] with "
                f"K >= 1 and M = D * F = {D} * {F} = {M}"
            )
        W = W.astype(jnp.float32)
        if chunk_size is not None and W.shape[0] > chunk_size:
            return chunked(W) if isinstance(W, jax.core.Tracer) else chunked_c(W)
        q_des, qd_des, q0, ctrl = prepare_c(W)
        return finish_c(W, q_des, qd_des, None if simulate is None else simulate(q0, ctrl))

    return fn


@functools.lru_cache(maxsize=32)
def _jitted(task, chunk_size, physics):
    return backend.jit(make_rollout(task, chunk_size, physics=physics))


def rollout(task: TaskSpec, W: Array, chunk_size: int | None = None, physics: str = "jax") -> Rollout:
    """make_rollout(task, chunk_size, physics=physics)(W), jitted; the compiled function is cached per task."""
    return _jitted(task, chunk_size, physics)(W)
