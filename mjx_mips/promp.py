"""Probabilistic Movement Primitives (Paraschos et al. 2013) as a pure-JAX pytree.

Conventions (used everywhere in mjx_mips):
- T timesteps, F basis functions per dimension, D dimensions (joints), M = D * F weights.
- Weights are ordered dimension-major: w = [w_1 (F), ..., w_D (F)], so that
  y_t = Psi_t^T w with Psi_t^T = I_D kron phi_t^T, i.e. y_t[d] = phi_t . w[d*F:(d+1)*F].
- `phi` [T, F] gives positions, `dphi` [T, F] velocities (d phi / dt, in 1/s).
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from mjx_mips.linalg import make_spd, symmetrize


class ProMP(NamedTuple):
    """A ProMP: p(w) = N(mu_w, Sigma_w), y_t = Psi_t^T w + eps, eps ~ N(0, Sigma_y).

    mu_w [M], Sigma_w [M, M], Sigma_y [D, D], phi [T, F], dphi [T, F].
    """

    mu_w: Array
    Sigma_w: Array
    Sigma_y: Array
    phi: Array
    dphi: Array

    @property
    def n_dims(self) -> int:
        return self.Sigma_y.shape[-1]

    @property
    def n_basis(self) -> int:
        return self.phi.shape[-1]

    @property
    def n_steps(self) -> int:
        return self.phi.shape[-2]


def _check_basis_args(n_steps: int, n_basis: int) -> None:
    if int(n_steps) < 2:
        raise ValueError(f"n_steps={n_steps}: need at least 2 timesteps")
    if int(n_basis) < 1:
        raise ValueError(f"n_basis={n_basis}: need at least 1 basis function")


def _gaussians(n_steps: int, n_basis: int, width: float | None):
    """Unnormalised Gaussians b [T, F], their phase derivative db [T, F], and the phase z [T]."""
    _check_basis_args(n_steps, n_basis)
    z = jnp.linspace(0.0, 1.0, n_steps)
    centers = jnp.linspace(0.0, 1.0, n_basis)
    if width is None:
        # One centre spacing as the standard deviation: neighbours overlap enough for a smooth
        # sum, little enough that each weight stays local in time.
        width = 1.0 / max(n_basis - 1, 1)
    if not width > 0:
        raise ValueError(f"width={width}: must be > 0")
    diff = z[:, None] - centers[None, :]
    b = jnp.exp(-0.5 * (diff / width) ** 2)
    db = -b * diff / width**2
    return b, db


def basis(n_steps: int, n_basis: int, width: float | None = None) -> Array:
    """Normalised Gaussian basis over phase z in [0, 1]. -> phi [T, F], rows sum to 1.

    width: standard deviation of each Gaussian in phase units (default: the centre spacing).
    """
    b, _ = _gaussians(n_steps, n_basis, width)
    return b / jnp.sum(b, axis=1, keepdims=True)


def basis_derivative(n_steps: int, n_basis: int, duration: float, width: float | None = None) -> Array:
    """Time derivative of `basis` for a movement lasting `duration` seconds. -> dphi [T, F] in 1/s."""
    if not duration > 0:
        raise ValueError(f"duration={duration}: must be > 0 seconds")
    b, db = _gaussians(n_steps, n_basis, width)
    s = jnp.sum(b, axis=1, keepdims=True)
    ds = jnp.sum(db, axis=1, keepdims=True)
    dphi_dz = (db * s - b * ds) / s**2
    return dphi_dz / duration


def _n_dims_of(n_weights: int, phi: Array) -> int:
    n_basis = phi.shape[-1]
    if n_weights % n_basis:
        raise ValueError(f"weights of size {n_weights} do not split into dimensions of {n_basis} basis functions")
    return n_weights // n_basis


def trajectories(W: Array, phi: Array) -> Array:
    """y = Psi^T w for each weight vector. W [..., M], phi [T, F] -> [..., T, D].

    Pass `dphi` instead of `phi` for velocities.
    """
    D = _n_dims_of(W.shape[-1], phi)
    Wd = W.reshape(W.shape[:-1] + (D, phi.shape[-1]))
    return jnp.einsum("...df,tf->...td", Wd, phi)


def psi_t(phi_t: Array, n_dims: int) -> Array:
    """Psi_t^T = I_D kron phi_t^T. phi_t [F] -> [D, M]."""
    return jnp.kron(jnp.eye(n_dims, dtype=phi_t.dtype), phi_t[None, :])


def least_squares_weights(Y: Array, phi: Array, reg: float = 1e-6) -> Array:
    """Ridge-regularised least-squares weights of each trajectory. Y [K, T, D], phi [T, F] -> W [K, M]."""
    F = phi.shape[-1]
    A = phi.T @ phi + reg * jnp.eye(F, dtype=phi.dtype)
    rhs = jnp.einsum("tf,ktd->kdf", phi, Y)
    Wd = jnp.linalg.solve(A, rhs.reshape(-1, F).T).T  # one solve for all K*D right-hand sides
    return Wd.reshape(Y.shape[0], -1)


def fit(Y: Array, phi: Array, dphi: Array, reg: float = 1e-6, min_var: float = 1e-8) -> ProMP:
    """Maximum-likelihood ProMP of a set of trajectories. Y [K, T, D] -> ProMP.

    Weights by regularised least squares per trajectory; mu_w and Sigma_w are their sample mean
    and (ML, 1/K) covariance; Sigma_y is the mean residual covariance over trajectories and time.
    """
    W = least_squares_weights(Y, phi, reg)
    mu_w = jnp.mean(W, axis=0)
    dW = W - mu_w
    Sigma_w = dW.T @ dW / W.shape[0]
    resid = Y - trajectories(W, phi)
    Sigma_y = jnp.einsum("ktd,kte->de", resid, resid) / (Y.shape[0] * Y.shape[1])
    return ProMP(mu_w, make_spd(Sigma_w, min_var), make_spd(Sigma_y, min_var), phi, dphi)


def make_promp(
    n_steps: int,
    n_basis: int,
    n_dims: int,
    duration: float,
    mu_w: Array | None = None,
    weight_std: float | Array = 1.0,
    obs_std: float = 1e-2,
    width: float | None = None,
) -> ProMP:
    """A ProMP with a diagonal weight covariance. weight_std: scalar, [D] (per joint) or [M]."""
    phi = basis(n_steps, n_basis, width)
    dphi = basis_derivative(n_steps, n_basis, duration, width)
    M = n_dims * n_basis
    mu_w = jnp.zeros(M) if mu_w is None else jnp.asarray(mu_w, jnp.float32)
    if mu_w.shape != (M,):
        raise ValueError(f"mu_w has shape {mu_w.shape}; expected ({M},) = n_dims * n_basis")
    std = jnp.asarray(weight_std, jnp.float32)
    if std.ndim == 1 and std.shape[0] == n_dims:
        std = jnp.repeat(std, n_basis)
    std = jnp.broadcast_to(std, (M,))
    Sigma_y = obs_std**2 * jnp.eye(n_dims)
    return ProMP(mu_w, jnp.diag(std**2), Sigma_y, phi, dphi)


def covariance_factor(Sigma: Array) -> Array:
    """A factor L with L L^T = Sigma [M, M]: the Cholesky factor, or, where float32 Cholesky
    breaks down (condition numbers near 1e7 give NaN), the symmetric square root from eigh with
    negative rounding errors clipped to zero."""
    S = symmetrize(Sigma)
    L = jnp.linalg.cholesky(S)
    evals, evecs = jnp.linalg.eigh(S)
    root = evecs * jnp.sqrt(jnp.maximum(evals, 0.0))[..., None, :]
    return jnp.where(jnp.all(jnp.isfinite(L)), L, root)


def sample_weights(promp: ProMP, key: Array, n: int) -> Array:
    """n weight vectors w ~ N(mu_w, Sigma_w). -> W [n, M]."""
    L = covariance_factor(promp.Sigma_w)
    z = jax.random.normal(key, (n, promp.mu_w.shape[0]), dtype=promp.mu_w.dtype)
    return promp.mu_w + z @ L.T


def mean_trajectory(promp: ProMP) -> tuple[Array, Array]:
    """Mean positions and velocities. -> (pos [T, D], vel [T, D])."""
    return trajectories(promp.mu_w, promp.phi), trajectories(promp.mu_w, promp.dphi)


def _blockwise_quadratic(Sigma_w: Array, phi: Array, n_dims: int) -> Array:
    """Psi_t^T Sigma_w Psi_t for every t. Sigma_w [M, M], phi [T, F] -> [T, D, D]."""
    F = phi.shape[-1]
    S = Sigma_w.reshape(n_dims, F, n_dims, F)
    return jnp.einsum("tf,dfeg,tg->tde", phi, S, phi)


def trajectory_covariance(promp: ProMP, include_noise: bool = True) -> tuple[Array, Array]:
    """Per-timestep covariance of positions and velocities. -> (pos [T, D, D], vel [T, D, D]).

    include_noise adds Sigma_y to the positions (the observation model's own noise).
    """
    D = promp.n_dims
    pos = _blockwise_quadratic(promp.Sigma_w, promp.phi, D)
    if include_noise:
        pos = pos + promp.Sigma_y
    vel = _blockwise_quadratic(promp.Sigma_w, promp.dphi, D)
    return pos, vel


def _raise_outside(t_index, n_steps: int) -> None:
    if not 0 <= int(t_index) < n_steps:
        raise ValueError(f"t_index={int(t_index)}: must be in [0, {n_steps}), a timestep of the ProMP")


def _check_t_index(t_index, n_steps: int) -> None:
    if isinstance(t_index, jax.core.Tracer):
        jax.debug.callback(_raise_outside, t_index, n_steps)
    else:
        _raise_outside(t_index, n_steps)


def condition(promp: ProMP, t_index: int | Array, y: Array, Sigma_obs: Array) -> ProMP:
    """Condition on passing through y [D] at timestep t_index with covariance Sigma_obs [D, D].

    Standard Gaussian conditioning: L = Sigma_w Psi_t (Sigma_obs + Psi_t^T Sigma_w Psi_t)^-1,
    mu_w' = mu_w + L (y - Psi_t^T mu_w), Sigma_w' = Sigma_w - L Psi_t^T Sigma_w.
    t_index must lie in [0, T): a ValueError says otherwise, at once for a Python integer and,
    for a traced one, when the computation runs (a host callback raises; JAX reports it as an
    XLA runtime error carrying the message), never a silent condition on another timestep.
    """
    _check_t_index(t_index, promp.n_steps)
    D = promp.n_dims
    P = psi_t(promp.phi[t_index], D)  # [D, M]
    SP = promp.Sigma_w @ P.T  # [M, D]
    innov_cov = symmetrize(Sigma_obs + P @ SP)
    gain = jnp.linalg.solve(innov_cov, SP.T).T  # [M, D]
    mu_w = promp.mu_w + gain @ (y - P @ promp.mu_w)
    Sigma_w = make_spd(promp.Sigma_w - gain @ SP.T)
    return promp._replace(mu_w=mu_w, Sigma_w=Sigma_w)


def blend_per_timestep(old: ProMP, new: ProMP, e: Array) -> ProMP:
    """The ProMP whose trajectory distribution moves from `old` to `new` by e_t at timestep t.

    e [T] in [0, 1]. In trajectory space, with E = diag(e) acting on every joint alike, the
    blend is the distribution of (I - E)^(1/2) y_old + E^(1/2) y_new for independent draws (mean
    (I - E) m_old + E m_new), so each timestep's marginal covariance is the convex combination
    (1 - e_t) C_old,t + e_t C_new,t and cross-time covariances mix accordingly. Projected back
    through the basis by least squares, P = I_D kron pinv(phi):

        mu_w    = (I_D kron pinv(phi) (I - E) phi) mu_old + (I_D kron pinv(phi) E phi) mu_new
        Sigma_w = A_o Sigma_old A_o^T + A_n Sigma_new A_n^T,  A_o = I_D kron pinv(phi) (I - E)^(1/2) phi,
                                                                A_n = I_D kron pinv(phi) E^(1/2) phi

    so e = 0 gives old and e = 1 gives new exactly (pinv(phi) phi = I for T >= F). Sigma_y is new's.
    """
    phi = old.phi
    D = old.n_dims
    pinv = jnp.linalg.pinv(phi)  # [F, T]
    e = jnp.clip(e, 0.0, 1.0)

    def through(weights_t: Array) -> Array:  # [T] -> I_D kron (pinv diag(w) phi) [M, M]
        return jnp.kron(jnp.eye(D, dtype=phi.dtype), pinv @ (weights_t[:, None] * phi))

    mu_w = through(1.0 - e) @ old.mu_w + through(e) @ new.mu_w
    A_o, A_n = through(jnp.sqrt(1.0 - e)), through(jnp.sqrt(e))
    Sigma_w = A_o @ old.Sigma_w @ A_o.T + A_n @ new.Sigma_w @ A_n.T
    return new._replace(mu_w=mu_w, Sigma_w=make_spd(Sigma_w))
