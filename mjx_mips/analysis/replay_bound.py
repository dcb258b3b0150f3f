"""How far MJX's float32 rollout may drift from MuJoCo C's float64 one through rounding alone: a
first-order worst-case bound per record (`rounding_bound`), the tolerance of every comparison of
the two (sweeps/replay.py, tests/test_replay.py, the replay of an export from the file alone in
tests/test_export.py).
"""
from __future__ import annotations

import numpy as np

U32 = 2.0**-24  # float32 unit roundoff


def rounding_bound(task, w: np.ndarray) -> dict:
    """A first-order worst-case bound on how far MJX's float32 rollout of one weight vector w [M]
    can drift from the float64 one through rounding alone, while no contact is active.

    u = 2^-24 (float32), gamma_k = k u. Per physics step, with F basis functions, nb bodies and
    nv dofs, the float32 step commits at most these local errors (componentwise, first order):
      controls   c = sum_f phi_f w_f + g sum_f dphi_f w_f:  gamma_(F+1) (sum |phi_f w_f| + g sum |dphi_f w_f|)
      forces     kp (c - q) - kv v:  gamma_4 (kp (|c| + |q|) + kv |v|); the bias (RNE): gamma_(4 nb) |bias|
      qacc       solve with M~ = M + h diag(kv) (implicitfast), backward error gamma_(4 nb + 2 nv) |M~|,
                 so |d qacc| <= |M~^-1| (|d f| + |d bias| + gamma_(4 nb + 2 nv) |M~| |qacc|)
      Euler      v' = v + h qacc: gamma_2 (|v| + h |qacc|) + h |d qacc|;  q' = q + h v': gamma_2 (|q| + h |v'|) + h |d v'|
    and the initial q_des[0] is off by gamma_F sum |phi_f w_f|. These local errors propagate
    through the float64 linearisation of the closed loop (A_m, B_m = mujoco.mjd_transitionFD
    along the float64 path): |e_n| <= |Phi(n, 0)| |e_0| + sum_m |Phi(n, m + 1)| (|B_m| |d c_m| + r_m),
    Phi(n, m) = A_(n-1) ... A_m formed exactly. The end effector adds |J_site| |e_q| (first
    order) and the float32 kinematics chain gamma_(4 nb) sum_b |xpos_b|. MuJoCo's own float64
    rounding (u = 1.1e-16) is neglected. It is a worst case (every rounding aligned, no
    cancellation), so it lies far above what rounding really does; it stays well below what a
    modelling difference (another control law, timestep or record offset) produces.

    Valid only while no contact is active: contact onset is not smooth, so the linearisation
    does not carry an error across it. -> {"q": [T] rad (largest joint), "ee": [T] m, each inf
    from the first record whose control step had a contact, "first_contact": that record or None}.
    """
    import mujoco

    from mjx_mips.rollout import check_model, servo_gains

    m = task.load_model()
    lay = check_model(task, m)
    if m.nq != m.nv:
        raise ValueError(f"task {task.name!r}: the bound is derived for hinge and slide joints only (nq = nv)")
    phi, dphi = (np.asarray(x, np.float64) for x in task.basis())
    F, T = phi.shape[1], phi.shape[0]
    wd = np.asarray(w, np.float64).reshape(len(task.joints), F)
    ff = np.asarray(lay.ff_gain)[:, None]
    act = list(lay.act_dim)
    u = ((wd @ phi.T) + ff * (wd @ dphi.T))[act].T  # [T, nu]
    du = ((F + 1) * U32 * (np.abs(wd) @ np.abs(phi).T + ff * (np.abs(wd) @ np.abs(dphi).T)))[act].T
    nv, nu, nb, h = m.nv, m.nu, m.nbody, m.opt.timestep
    kp, kv = servo_gains(m)
    dof = [int(m.jnt_dofadr[m.actuator_trnid[a, 0]]) for a in range(nu)]
    g_solve, g_bias, g_kin = (4 * nb + 2 * nv) * U32, 4 * nb * U32, 4 * nb * U32
    d = mujoco.MjData(m)
    d.qpos[list(lay.qpos_adr)] = (wd @ phi.T)[:, 0]
    ns = 2 * nv
    A, B, M, J = np.zeros((ns, ns)), np.zeros((ns, nu)), np.zeros((nv, nv)), np.zeros((3, nv))
    e0 = np.zeros(ns)
    e0[list(lay.dof_adr)] = F * U32 * (np.abs(wd) @ np.abs(phi).T)[:, 0]
    Phi0, G, S = np.eye(ns), np.zeros((0, ns, ns)), np.zeros((0, ns))
    bq, bee = np.full(T, np.inf), np.full(T, np.inf)
    first = None

    def record(t):
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_jacSite(m, d, J, None, lay.site)
        e = np.abs(Phi0) @ e0 + np.einsum("mij,mj->i", np.abs(G), S)
        bq[t] = e[:nv].max()
        kin = g_kin * np.sum(np.linalg.norm(d.xpos, axis=1))
        bee[t] = np.linalg.norm(np.abs(J) @ e[:nv]) + kin

    record(0)
    for t in range(1, T):
        d.ctrl[:] = u[t]
        for _ in range(task.substeps):
            mujoco.mj_forward(m, d)
            if d.ncon:
                first = t
                break
            mujoco.mjd_transitionFD(m, d, 1e-6, 1, A, B, None, None)
            mujoco.mj_fullM(m, d, M)
            Mt = M.copy()
            Mt[dof, dof] += h * kv
            f = np.zeros(nv)
            f[dof] = kp * (np.abs(d.ctrl) + np.abs(d.qpos[dof])) + kv * np.abs(d.qvel[dof])
            qacc = d.qacc.copy()
            dqacc = np.abs(np.linalg.inv(Mt)) @ (4 * U32 * f + g_bias * np.abs(d.qfrc_bias) + g_solve * np.abs(Mt) @ np.abs(qacc))
            mujoco.mj_step(m, d)
            r_v = 2 * U32 * (np.abs(d.qvel) + h * np.abs(qacc)) + h * dqacc
            r_q = 2 * U32 * (np.abs(d.qpos) + h * np.abs(d.qvel)) + h * r_v
            G = np.einsum("ij,mjk->mik", A, G)
            Phi0 = A @ Phi0
            G = np.concatenate([G, np.eye(ns)[None]])
            S = np.concatenate([S, (np.abs(B) @ du[t] + np.concatenate([r_q, r_v]))[None]])
        if first is not None:
            break
        record(t)
    return {"q": bq, "ee": bee, "first_contact": first}
