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

from mjx_mips.linalg import eigen_floor, make_spd, matrix_function, symmetrize
from mjx_mips.numerics import at_precision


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


def mix_per_weight(old: ProMP, new: ProMP, e_w: Array) -> ProMP:
    """The ProMP whose weight i moves from `old` to `new` by e_w[i], with no projection.

    e_w [M] in [0, 1]. With A = diag(sqrt(e_w)), B = diag(sqrt(1 - e_w)), the result is the
    distribution of B w_old + A w_new for independent draws, its mean taken as the convex one:

        mu_w    = e_w * mu_new + (1 - e_w) * mu_old
        Sigma_w = A Sigma_new A + B Sigma_old B          (a sum of two PSD matrices: PSD)
        Sigma_y = mean(e_w) Sigma_new_y + (1 - mean(e_w)) Sigma_old_y

    so every weight's variance is the convex combination e Var_new + (1 - e) Var_old, and a block
    of weights with e_w = 0 keeps old's marginal exactly (cross-covariances with weights of other
    e_w shrink by sqrt(e_i e_j) + sqrt((1 - e_i)(1 - e_j)) <= 1). e_w = 0 returns old and
    e_w = 1 returns new, bitwise (x * 1 + y * 0 = x in IEEE arithmetic for finite y).
    """
    e = jnp.clip(e_w, 0.0, 1.0)
    a, b = jnp.sqrt(e), jnp.sqrt(1.0 - e)
    mu_w = e * new.mu_w + (1.0 - e) * old.mu_w
    Sigma_w = a[:, None] * new.Sigma_w * a[None, :] + b[:, None] * old.Sigma_w * b[None, :]
    share = jnp.mean(e)
    Sigma_y = share * new.Sigma_y + (1.0 - share) * old.Sigma_y
    return new._replace(mu_w=mu_w, Sigma_w=Sigma_w, Sigma_y=Sigma_y)


def relevant_directions(phi: Array, relevant: Array, tol: float) -> tuple[Array, Array]:
    """The weight directions that move the relevant timesteps, per joint.

    phi [T, F], relevant [T] bool -> (V [F, F] orthogonal, keep [F] bool): V's columns are the
    right-singular vectors of diag(relevant) phi, keep marks those whose singular value is at
    least tol times the largest (none when no timestep is relevant). A direction left out moves
    every relevant timestep by less than tol * s_1 per unit of its coordinate.
    """
    _, s, Vt = jnp.linalg.svd(jnp.where(relevant[:, None], phi, 0.0), full_matrices=True)
    s = jnp.zeros(phi.shape[-1], phi.dtype).at[: s.shape[0]].set(s)  # T < F: the missing ones are 0
    return Vt.T, (s >= tol * s[0]) & (s[0] > 0)


def _rotate(S: Array, V: Array, n_dims: int, inverse: bool = False) -> Array:
    """U^T S U (or U S U^T), U = I_D kron V, for S [M, M]; for a vector S [M], U^T S (or U S)."""
    F = V.shape[0]
    R = V.T if inverse else V
    if S.ndim == 1:
        return jnp.einsum("df,fi->di", S.reshape(n_dims, F), R).reshape(-1)
    S4 = S.reshape(n_dims, F, n_dims, F)
    return jnp.einsum("fi,dfeg,gj->diej", R, S4, R).reshape(S.shape)


class ConditionalInfo(NamedTuple):
    """How `keep_conditional` formed its update (scalars, for the metrics).

    widened: the share of the relevant directions in which the new fit is wider than the current
    distribution (whitened by it), where the gain was bounded; correlation: the largest canonical
    correlation between the relevant and the other directions before it was bounded at 1 (above 1
    only by rounding); fallback: 1 where the bounded conditional was not finite and the update fell
    back to the independent one (new's marginal on the relevant directions, the current one's on
    the rest)."""

    widened: Array
    correlation: Array
    fallback: Array


def _masked_power(S: Array, mask: Array, power: float, floor: Array) -> Array:
    """The block S[mask, mask] to the power `power`, eigenvalues floored at `floor`, in a matrix of
    S's size that is zero outside the block. S [M, M], mask [M] 0/1 -> [M, M]."""
    inside = mask[:, None] * S * mask[None, :] + jnp.diag(1.0 - mask)  # block-diag(S_block, I)
    return mask[:, None] * matrix_function(inside, lambda x: jnp.maximum(x, floor) ** power) * mask[None, :]


def _bounded_conditional(m_old: Array, m_new: Array, S_old: Array, S_new: Array, k: Array):
    """Jeffrey's rule in rotated coordinates, whitened and with its gain bounded (see
    keep_conditional). k [M] 1 on the relevant coordinates (a), 0 on the rest (b).
    -> (mean [M], cov [M, M], widened share, largest correlation)."""
    b = 1.0 - k
    n_a, n_b = jnp.sum(k), jnp.sum(b)
    S_aa, S_bb = k[:, None] * S_old * k[None, :], b[:, None] * S_old * b[None, :]
    # A jitter relative to each block's own scale: a converged relevant block (variances 1e-8 of the
    # rest's) is whitened by its own size, and an eigenvalue below the block's resolution is raised to it.
    floor_a, floor_b = eigen_floor(S_aa, n=n_a), eigen_floor(S_bb, n=n_b)
    Wa, Ra = _masked_power(S_aa, k, -0.5, floor_a), _masked_power(S_aa, k, 0.5, floor_a)
    Wb, Rb = _masked_power(S_bb, b, -0.5, floor_b), _masked_power(S_bb, b, 0.5, floor_b)
    # Canonical correlations of b with a: at most 1 for any PSD matrix; rounding can push them over,
    # which would make the conditional covariance below negative.
    C = Wb @ (b[:, None] * S_old * k[None, :]) @ Wa
    P, sv, Qt = jnp.linalg.svd(C)
    C = (P * jnp.minimum(sv, 1.0)) @ Qt
    # The new fit's relevant block in the current one's whitened coordinates: eigenvalues above 1
    # are directions the fit widened. The gain is bounded there, so that the rest inherits at most
    # its current variance through the conditional: no product of rounding errors can grow it.
    G = Wa @ (k[:, None] * S_new * k[None, :]) @ Wa
    lam, Q = jnp.linalg.eigh(symmetrize(G))
    wide = lam > 1.0  # only the a-block's eigenvalues can be: G is zero outside it
    shrink = (Q * jnp.where(wide, 1.0 / jnp.sqrt(jnp.where(wide, lam, 1.0)), 1.0)) @ Q.T
    H = Rb @ C @ (k[:, None] * shrink * k[None, :]) @ Wa  # [b rows, a columns]: S_ba S_aa^-1 where nothing binds
    schur = Rb @ (jnp.diag(b) - C @ C.T) @ Rb  # S_bb - S_ba S_aa^-1 S_ab, PSD as the correlations are <= 1
    mean = k * m_new + b * m_old + H @ (k * (m_new - m_old))
    L = jnp.diag(k) + H
    cov = L @ S_new @ L.T + schur
    # L's columns vanish outside a, so L S_new L^T sees only S_new's a-block: a ~ new's marginal.
    return mean, cov, jnp.sum(wide) / jnp.maximum(n_a, 1.0), jnp.max(sv)


@at_precision("conditional")
def keep_conditional(old: ProMP, new: ProMP, relevant: Array, tol: float = 0.01) -> tuple[ProMP, ConditionalInfo]:
    """Jeffrey's rule: new's marginal over the relevant timesteps, old's conditional given them.

    relevant [T] bool. In the coordinates u = U^T w, U = I_D kron V (`relevant_directions`), split
    into the directions that move the relevant timesteps (a) and the rest (b):

        a     ~ N(m_new,a, S_new,aa)                                   (new's, the reference fit)
        b | a ~ N(m_old,b + H (a - m_old,a), S_old,bb - H S_old,ab),   H = S_old,ba S_old,aa^-1

    so the trajectory distribution at the relevant timesteps is new's (up to the directions below
    tol, which move them by less than tol * s_1 each), and whatever does not move them keeps old's
    distribution given them: its variance where old had no correlation with them, exactly.

    Formed so that no rounding can blow it up (docs/method.md, "Numerical policy"): each block is
    whitened by its own eigen-decomposition, eigenvalues floored at its resolution (`eigen_floor`
    of the block: 1e-6 of its mean variance), H = R_b C W_a with W_a = S_aa^-1/2, R_b = S_bb^1/2
    and C = W_b S_ba W_a the canonical cross-correlation, its singular values bounded by 1 (which
    keeps the conditional covariance R_b (I - C C^T) R_b PSD); and where the new fit widens a
    relevant direction (an eigenvalue above 1 of W_a S_new,aa W_a) the gain is scaled down along
    it by 1/sqrt(eigenvalue), so that the rest's covariance, S_b|a + H S_new,aa H^T, never exceeds
    old's S_bb. Where nothing binds (a PSD old, a fit that does not widen the relevant block,
    eigenvalues above the floors) this is the rule above; the info says how often something bound
    (`ConditionalInfo`). A result that is not finite falls back to the independent update (H = 0:
    new's marginal on a, old's on b), and where that is not finite either (the fit itself is not),
    to old; both are counted. No relevant direction returns old, all
    return new, bitwise. Sigma_y is new's where any direction is relevant.
    """
    D = old.n_dims
    V, keep_f = relevant_directions(old.phi, relevant, tol)
    k = jnp.tile(keep_f, D).astype(old.mu_w.dtype)  # [M]: 1 on the relevant coordinates (a)
    m_old, m_new = _rotate(old.mu_w, V, D), _rotate(new.mu_w, V, D)
    S_old, S_new = symmetrize(_rotate(old.Sigma_w, V, D)), symmetrize(_rotate(new.Sigma_w, V, D))
    mean, cov, widened, correlation = _bounded_conditional(m_old, m_new, S_old, S_new, k)
    finite = lambda *xs: jnp.all(jnp.array([jnp.all(jnp.isfinite(x)) for x in xs]))  # noqa: E731
    formed = finite(mean, cov)
    mean = jnp.where(formed, mean, k * m_new + (1.0 - k) * m_old)  # else the independent update
    cov = jnp.where(formed, cov, k[:, None] * S_new * k[None, :] + (1.0 - k)[:, None] * S_old * (1.0 - k)[None, :])
    mu_w = _rotate(mean, V, D, inverse=True)
    Sigma_w = make_spd(_rotate(symmetrize(cov), V, D, inverse=True))
    none, every = ~jnp.any(keep_f), jnp.all(keep_f)
    pick = lambda a, b, c: jnp.where(none, a, jnp.where(every, b, c))  # noqa: E731
    mu_w, Sigma_w = pick(old.mu_w, new.mu_w, mu_w), pick(old.Sigma_w, new.Sigma_w, Sigma_w)
    kept = ~finite(mu_w, Sigma_w, new.Sigma_y)  # not even the independent update: a non-finite fit
    promp = new._replace(mu_w=jnp.where(kept, old.mu_w, mu_w), Sigma_w=jnp.where(kept, old.Sigma_w, Sigma_w),
                         Sigma_y=jnp.where(none | kept, old.Sigma_y, new.Sigma_y))
    zero = jnp.zeros((), old.mu_w.dtype)
    fallback = jnp.where(kept, 2.0, pick(zero, zero, (~formed).astype(old.mu_w.dtype)))
    return promp, ConditionalInfo(pick(zero, zero, widened), pick(zero, zero, correlation), fallback.astype(old.mu_w.dtype))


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
