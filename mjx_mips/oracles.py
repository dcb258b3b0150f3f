"""The float64 NumPy references the package is checked against, each written out as the paper
or the method states it: the printed EM equations (eqs 2, 3, 5, 6, 7; also what `sweeps/bench.py`
and `sweeps/precision.py` compare with), the M-step term by term, the equal-frequency MI from
explicit counts, REPS' weights, KL and dual, the blend in trajectory space and Jeffrey's rule with
its partition written out. One home for them: the tests import them from here, never from each
other.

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


def mstep_loops(mu_k, Sigma_k, Y, delta, phi):
    """Eqs 5-7 term by term (for k, for t), the check on `mstep`'s vectorised sums.
    mu_k [K, M], Sigma_k [K, M, M], Y [K, T, D], delta [K, T], phi [T, F]. -> (mu_w, Sigma_w, Sigma_y)."""
    K, T, D = Y.shape
    M = mu_k.shape[1]
    tot = 0.0
    mu = np.zeros(M)
    for k in range(K):
        for t in range(T):
            tot += delta[k, t]
            mu += delta[k, t] * mu_k[k]
    mu /= tot
    Sw = np.zeros((M, M))
    Sy = np.zeros((D, D))
    for k in range(K):
        for t in range(T):
            P = np.kron(np.eye(D), phi[t][None, :])  # Psi_t^T [D, M]
            dm = mu - mu_k[k]
            Sw += delta[k, t] * (Sigma_k[k] + np.outer(dm, dm))
            r = Y[k, t] - P @ mu_k[k]
            Sy += delta[k, t] * (P @ Sigma_k[k] @ P.T + np.outer(r, r))
    return mu, Sw / tot, Sy / tot


def em_step_loops(mu_w, Sigma_w, Sigma_y, phi, Y, delta, estep: str = "trajectory"):
    """`em_step` with the M-step term by term (`mstep_loops`); c as there, an explicit array."""
    c = delta / delta.mean(1, keepdims=True) if estep == "weighted" else np.ones_like(delta)
    mu_k, Sigma_k = posterior(mu_w, Sigma_w, Sigma_y, phi, Y, c)
    return mstep_loops(mu_k, Sigma_k, Y, delta, phi)


# --------------------------------------------------------------------------- the basis
def psi_t(phi_t: np.ndarray, n_dims: int) -> np.ndarray:
    """Psi_t^T [D, M] written out: row d holds phi_t [F] in columns d*F .. (d+1)*F."""
    F = phi_t.shape[0]
    P = np.zeros((n_dims, n_dims * F))
    for d in range(n_dims):
        P[d, d * F : (d + 1) * F] = phi_t
    return P


# --------------------------------------------------------------------------- mutual information
def equal_frequency_bins(x: np.ndarray, n_bins: int) -> np.ndarray:
    """The bin of each value [K]: its stable rank (ties by index) times B // K."""
    rank = np.empty(len(x), np.int64)
    rank[np.argsort(x, kind="stable")] = np.arange(len(x))
    return rank * n_bins // len(x)


def mutual_information(x, y, n_bins: int, miller_madow: bool = False) -> float:
    """Plug-in MI (nats) of x [K] and y [K] binned at equal frequency, from the explicit joint
    counts; miller_madow adds (|x bins| + |y bins| - |joint cells| - 1) / 2K; clipped to [0, log B]."""
    bx, by = equal_frequency_bins(np.asarray(x), n_bins), equal_frequency_bins(np.asarray(y), n_bins)
    K = len(bx)
    joint = np.zeros((n_bins, n_bins))
    np.add.at(joint, (bx, by), 1.0)
    p = joint / K
    px, py = p.sum(1), p.sum(0)
    nz = p > 0
    val = np.sum(p[nz] * np.log(p[nz] / np.outer(px, py)[nz]))
    if miller_madow:
        val += ((px > 0).sum() + (py > 0).sum() - nz.sum() - 1) / (2 * K)
    return min(max(val, 0.0), np.log(n_bins))


# --------------------------------------------------------------------------- REPS
def reps_kl(d, n=None) -> float:
    """KL(d || uniform over n) of normalised weights d [K] (n = K by default), 0 log 0 = 0."""
    d = np.asarray(d, np.float64)
    n = len(d) if n is None else n
    nz = d > 0
    return float(np.sum(d[nz] * np.log(d[nz] * n)))


def reps_weights(R, eta):
    """exp((R - max R) / eta) normalised: REPS' weights [K] of rewards R [K] at temperature eta."""
    e = np.exp((R - R.max()) / eta)
    return e / e.sum()


def reps_dual(eta, R, eps):
    """REPS' dual g(eta) = max R + eta (eps + log mean exp((R - max R) / eta)); eta [...] broadcast."""
    eta = np.asarray(eta, np.float64)[..., None]
    m = R.max()
    return m + eta[..., 0] * (eps + np.log(np.mean(np.exp((R - m) / eta), axis=-1)))


# --------------------------------------------------------------------------- per-timestep updates
def blend(mu_o, S_o, mu_n, S_n, phi, n_dims: int, e):
    """mi_em_blend's step written out in trajectory space: the [T*D] time-major trajectory
    distributions of the old (o) and new (n) ProMP, E = diag(e_t) [T] on every joint, mean
    (I - E) m_o + E m_n and covariance sqrt(I-E) C_o sqrt(I-E) + sqrt(E) C_n sqrt(E), then least
    squares back to the weights. -> (mu_w [M], Sigma_w [M, M])."""
    P = np.concatenate([psi_t(phi[t], n_dims) for t in range(phi.shape[0])])  # Psi^T [T*D, M]
    E = np.kron(np.diag(e), np.eye(n_dims))
    I = np.eye(E.shape[0])
    m = (I - E) @ P @ mu_o + E @ P @ mu_n
    C = np.sqrt(I - E) @ P @ S_o @ P.T @ np.sqrt(I - E) + np.sqrt(E) @ P @ S_n @ P.T @ np.sqrt(E)
    back = np.linalg.pinv(P)
    return back @ m, back @ C @ back.T


def matrix_power(S, power):
    """S^power of a symmetric positive definite S through its eigendecomposition."""
    w, Q = np.linalg.eigh(S)
    return (Q * w**power) @ Q.T


def jeffrey(mo, So, mn, Sn, phi, n_dims: int, relevant, tol, bounded: bool = True):
    """mi_em_cond's update (Jeffrey's rule) with the relevant directions and the partition written
    out: the new fit (mn, Sn) on the directions the relevant timesteps' basis rows span (singular
    values >= tol times the largest), the old distribution (mo, So) conditioned on them elsewhere.
    bounded: the gain bounded where the new fit widens a relevant direction (`keep_conditional`):
    H_w = H S_aa^1/2 P S_aa^-1/2, P = min(1, G^-1/2) for G = S_aa^-1/2 S_new,aa S_aa^-1/2.
    phi [T, F], relevant [T] bool. -> (mu_w [M], Sigma_w [M, M], the kept directions [F] bool)."""
    _, s, Vt = np.linalg.svd(np.where(relevant[:, None], phi, 0.0))
    s = np.concatenate([s, np.zeros(phi.shape[1] - s.size)])
    keep = (s >= tol * s[0]) & (s[0] > 0)
    U = np.kron(np.eye(n_dims), Vt.T)
    k = np.tile(keep, n_dims)
    a, b = np.flatnonzero(k), np.flatnonzero(~k)
    mo_r, mn_r, So_r, Sn_r = U.T @ mo, U.T @ mn, U.T @ So @ U, U.T @ Sn @ U
    Saa, Sna = So_r[np.ix_(a, a)], Sn_r[np.ix_(a, a)]
    H = So_r[np.ix_(b, a)] @ np.linalg.inv(Saa)
    Hw = H
    if bounded:
        G = matrix_power(Saa, -0.5) @ Sna @ matrix_power(Saa, -0.5)
        w, Q = np.linalg.eigh(G)
        P = (Q * np.minimum(1.0, w ** -0.5)) @ Q.T
        Hw = H @ matrix_power(Saa, 0.5) @ P @ matrix_power(Saa, -0.5)
    m = np.empty_like(mo)
    m[a] = mn_r[a]
    m[b] = mo_r[b] + Hw @ (mn_r[a] - mo_r[a])
    C = np.empty_like(So)
    C[np.ix_(a, a)] = Sna
    C[np.ix_(a, b)] = Sna @ Hw.T
    C[np.ix_(b, a)] = C[np.ix_(a, b)].T
    C[np.ix_(b, b)] = So_r[np.ix_(b, b)] - H @ So_r[np.ix_(a, b)] + Hw @ Sna @ Hw.T
    return U @ m, U @ C @ U.T, keep
