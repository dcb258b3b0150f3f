"""The printed EM equations (paper eqs 2, 3, 5, 6, 7) in float64 NumPy, literally: the reference
that tests check `mjx_mips.em` against and that `sweeps/bench.py` times and compares with.

Nothing here is meant to be fast: the E-step inverts the (T*D) x (T*D) matrix of eqs 2-3 itself
(once for all trajectories when every observation has the same precision), which `em.py` never
forms. Weights are dimension-major (see promp.py): Psi_t^T = I_D kron phi_t^T.
"""
from __future__ import annotations

import numpy as np


def psi_T(phi: np.ndarray, n_dims: int) -> np.ndarray:
    """Psi^T [T*D, M]: the rows Psi_t^T = I_D kron phi_t^T stacked over t. phi [T, F]."""
    return np.concatenate([np.kron(np.eye(n_dims), phi[t][None, :]) for t in range(phi.shape[0])])


def posterior(mu_w, Sigma_w, Sigma_y, phi, Y, c=None):
    """Eqs 2-3 with the (T*D) x (T*D) matrix I_T kron Sigma_y + Psi^T Sigma_w Psi inverted directly.

    Y [K, T, D]; c [K, T] > 0 scales the precision of observation (k, t) (noise block Sigma_y / c_kt);
    None is the paper's c = 1, for which one inverse serves every trajectory.
    -> (mu_k [K, M], Sigma_k [K, M, M]).
    """
    K, T, D = Y.shape
    P = psi_T(phi, D)
    resid = Y.reshape(K, T * D) - P @ mu_w
    if c is None:
        gain = Sigma_w @ P.T @ np.linalg.inv(np.kron(np.eye(T), Sigma_y) + P @ Sigma_w @ P.T)
        Sigma = Sigma_w - gain @ P @ Sigma_w
        return mu_w + resid @ gain.T, np.broadcast_to(Sigma, (K,) + Sigma.shape)
    mus, Sigmas = [], []
    for k in range(K):
        noise = np.zeros((T * D, T * D))
        for t in range(T):
            noise[t * D : (t + 1) * D, t * D : (t + 1) * D] = Sigma_y / c[k, t]
        gain = Sigma_w @ P.T @ np.linalg.inv(noise + P @ Sigma_w @ P.T)
        mus.append(mu_w + gain @ resid[k])
        Sigmas.append(Sigma_w - gain @ P @ Sigma_w)
    return np.array(mus), np.array(Sigmas)


def mstep(mu_k, Sigma_k, Y, delta, phi):
    """Eqs 5-7 with weights delta [K, T]. mu_k [K, M], Sigma_k [K, M, M], Y [K, T, D]
    -> (mu_w [M], Sigma_w [M, M], Sigma_y [D, D])."""
    K, T, D = Y.shape
    total = delta.sum()
    w = delta.sum(1)  # eqs 5-6 see only the per-trajectory sums
    mu = (w @ mu_k) / total
    dm = mu_k - mu
    Sigma_w = (np.einsum("k,kmn->mn", w, Sigma_k) + (w[:, None] * dm).T @ dm) / total
    P = psi_T(phi, D)
    Sigma_y = np.zeros((D, D))
    for t in range(T):
        Pt = P[t * D : (t + 1) * D]  # Psi_t^T [D, M]
        r = Y[:, t] - mu_k @ Pt.T  # [K, D]
        quad = np.einsum("k,dm,kmn,en->de", delta[:, t], Pt, Sigma_k, Pt)
        Sigma_y += quad + (delta[:, t, None] * r).T @ r
    return mu, Sigma_w, Sigma_y / total


def em_step(mu_w, Sigma_w, Sigma_y, phi, Y, delta, estep: str = "trajectory"):
    """One EM iteration. estep "trajectory": c = 1 (as printed); "weighted": c_kt = delta_kt /
    mean_t delta_kt, as `mjx_mips.em` documents. -> (mu_w, Sigma_w, Sigma_y)."""
    c = delta / delta.mean(1, keepdims=True) if estep == "weighted" else None
    mu_k, Sigma_k = posterior(mu_w, Sigma_w, Sigma_y, phi, Y, c)
    return mstep(mu_k, Sigma_k, Y, delta, phi)
