"""Weighted EM for ProMPs (paper eqs 2-7): the E-step and the M-step.

Data: K trajectories Y [K, T, D] observed at every timestep of the ProMP's basis, and a
non-negative importance delta [K, T] for each observation y_t^k (eq 1 and the other importances
live in `mjx_mips.weighting`).

E-step (eqs 2-3), in information form. The posterior of trajectory k's weights has precision
    Lambda_k = Sigma_w^-1 + sum_t c_kt Psi_t Sigma_y^-1 Psi_t^T = Sigma_w^-1 + kron(Sigma_y^-1, G_k),
    G_k = sum_t c_kt phi_t phi_t^T  [F, F]
(dimension-major weights make the data term a Kronecker product), so the (T*D) x (T*D) matrix of
the printed equations is never formed. c_kt scales the precision of observation (k, t):
- estep="trajectory": c = 1, the paper as printed (delta enters the M-step only). All K posteriors
  then share one covariance, factored once.
- estep="weighted": c_kt = delta_kt / mean_t delta_kt, i.e. observation noise Sigma_y / c_kt. The
  normalisation makes a trajectory with constant delta reduce to the "trajectory" variant.
We factor Lambda_k in whitened coordinates: with Sigma_w = L L^T,
    Lambda_k = L^-T B_k L^-1,  B_k = I + L^T kron(Sigma_y^-1, G_k) L,
so Sigma_k = L B_k^-1 L^T and mu_k = mu_w + Sigma_k sum_t c_kt Psi_t Sigma_y^-1 (y_t - Psi_t^T mu_w).
B_k has every eigenvalue >= 1 and Sigma_w^-1 (condition number up to 1e6 after make_spd) is never
formed in float32. The triangular factor of B_k comes from a QR of square-root factors, not from a
Cholesky of B_k: see _posterior_factors for why.

M-step (eqs 5-7, without the Omega of the dimensionality-reduced version), weights delta_kt:
    mu_w    = sum_kt delta_kt mu_k / sum delta
    Sigma_w = sum_kt delta_kt [Sigma_k + (mu_w - mu_k)(mu_w - mu_k)^T] / sum delta
    Sigma_y = sum_kt delta_kt [Psi_t^T Sigma_k Psi_t + r r^T] / sum delta,  r = y_t^k - Psi_t^T mu_k.
The sums over t in the first two only see w_k = sum_t delta_kt. With delta = eta_t * d_k,
w_k = d_k * sum_t eta_t: the "trajectory" variant then gives the same mu_w, Sigma_w as the
reward-weighted reference (delta = d_k); only Sigma_y sees eta_t (docs/method.md).

Public entry points are jit-decorated (string/int options static) so that eager calls compile
once; inside an outer jit they are inlined.
"""
from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
from jax import Array
from jax.scipy.linalg import solve_triangular

from mjx_mips.linalg import make_spd, symmetrize
from mjx_mips.numerics import at_precision
from mjx_mips.promp import ProMP, trajectories

ESTEPS = ("trajectory", "weighted")  # the E-step variants; see the module docstring


def _check_estep(estep: str) -> None:
    if estep not in ESTEPS:
        raise ValueError(f"estep={estep!r}: must be one of {ESTEPS}")


# --------------------------------------------------------------------------- E-step (eqs 2-3)


def _kron(A: Array, G: Array) -> Array:
    """kron(A, G) with dimension-major blocks. A [D, E], G [..., F, H] -> [..., D*F, E*H]."""
    (D, E), (F, H) = A.shape[-2:], G.shape[-2:]
    return jnp.einsum("de,...fh->...dfeh", A, G).reshape(G.shape[:-2] + (D * F, E * H))


def _estep_weights(delta: Array, estep: str) -> Array | None:
    """Observation-precision scales c [K, T] of the E-step, or None for c = 1 (shared posterior)."""
    _check_estep(estep)
    if estep == "trajectory":
        return None
    mean = jnp.mean(delta, axis=1, keepdims=True)
    # A trajectory with zero total weight does not enter the M-step; any finite c will do.
    return jnp.where(mean > 0, delta / jnp.where(mean > 0, mean, 1.0), 1.0)


def _after(x, *deps):
    """x, made available only once `deps` are computed (an optimization barrier).

    jaxlib's CPU LAPACK kernels (0.10.2) split a batched call over the intra-op thread pool and
    block a pool thread until the pieces finish; two such calls running at once can block every
    thread and deadlock (seen on 2 cores: sorgqr and strsm both waiting in ParallelBatchMap).
    Chaining each LAPACK call here after the previous one keeps XLA from scheduling two together,
    also when a caller vmaps em_step. It costs nothing on GPU, where the calls run in order anyway.
    """
    return jax.lax.optimization_barrier((x, deps))[0]


def _posterior_factors(promp: ProMP, Y: Array, c: Array | None) -> tuple[Array, Array]:
    """mu_k [K, M] and a factor V with Sigma_k = V V^T: V [M, M] shared if c is None, else [K, M, M].

    Square-root information form: the posterior is the regularised least-squares problem
        min_z |z|^2 + sum_t c_kt |Ly^-1 (y_t - Psi_t^T (mu_w + L z))|^2,   w = mu_w + L z,
    with Sigma_w = L L^T, Sigma_y = Ly Ly^T, solved by QR instead of normal equations:
    1. QR of the weighted basis with the data appended, [diag(sqrt c_k) phi | sqrt(c_k) r_k] ->
       [[Rg_k, p_k], [0, .]]: Rg_k^T Rg_k = G_k compresses the T timesteps to F rows, and
       p_k = Qg_k^T sqrt(c_k) r_k is the data seen through them;
    2. QR of [[I, 0], [kron(Ly^-1, Rg_k) L, beta_k]] -> [[R_k, u_k], [0, .]] with beta_k =
       vec(p_k Ly^-T): R_k^T R_k = B_k is the whitened precision and z_k = R_k^-1 u_k.
    Nothing is squared: B_k is never formed, so there is no Cholesky to break down when the noise
    is orders of magnitude below the prior variance and some directions go unobserved (it did,
    in float32), and every singular value of the stack is >= 1, so R_k is always invertible.
    Appending the right-hand sides lets both QRs skip forming Q (only R is computed).
    In the shared case (c = 1) one QR serves all K trajectories, their data side by side.
    """
    phi = promp.phi
    K, T, D = Y.shape
    F = phi.shape[-1]
    M = promp.mu_w.shape[-1]
    Fr = min(T, F)  # rows of Rg
    L = jnp.linalg.cholesky(symmetrize(promp.Sigma_w))  # [M, M]
    Ly = jnp.linalg.cholesky(symmetrize(_after(promp.Sigma_y, L)))  # [D, D]
    Ly_inv = solve_triangular(Ly, jnp.eye(D, dtype=Y.dtype), lower=True)

    resid = Y - trajectories(promp.mu_w, phi)  # [K, T, D]: data relative to the prior mean
    if c is None:
        # [T, F + K*D]: the basis, then every trajectory's residuals as extra columns.
        wide = jnp.concatenate([phi, jnp.transpose(resid, (1, 0, 2)).reshape(T, K * D)], axis=1)
        top = jnp.linalg.qr(_after(wide, Ly_inv), mode="r")[:Fr]  # [Fr, F + K*D]
        Rg = top[:, :F]
        proj = jnp.transpose(top[:, F:].reshape(Fr, K, D), (1, 0, 2))  # [K, Fr, D]
    else:
        sc = jnp.sqrt(c)[..., None]  # [K, T, 1]
        # An observation of zero precision carries no information, and a NaN there none either.
        wres = jnp.where(sc > 0, sc * resid, 0.0)
        aug = jnp.concatenate([sc * phi, wres], axis=-1)  # [K, T, F + D]
        top = jnp.linalg.qr(_after(aug, Ly_inv), mode="r")[:, :Fr]  # [K, Fr, F + D]
        Rg, proj = top[..., :F], top[..., F:]
    beta = jnp.swapaxes(proj @ Ly_inv.T, -1, -2).reshape(K, D * Fr)  # vec(p Ly^-T), dimension-major

    Qt = _kron(Ly_inv, Rg) @ L  # [.., D*Fr, M]
    if c is None:
        stack = jnp.block([[jnp.eye(M, dtype=Y.dtype), jnp.zeros((M, K), Y.dtype)], [Qt, beta.T]])
        top = jnp.linalg.qr(stack, mode="r")[:M]  # [M, M + K]
        R, u = top[:, :M], top[:, M:].T  # [M, M], [K, M]
    else:
        eye = jnp.broadcast_to(jnp.eye(M, dtype=Y.dtype), (K, M, M))
        stack = jnp.concatenate(
            [jnp.concatenate([eye, jnp.zeros((K, M, 1), Y.dtype)], axis=-1),
             jnp.concatenate([Qt, beta[..., None]], axis=-1)],
            axis=-2,
        )  # [K, M + D*Fr, M + 1]
        top = jnp.linalg.qr(stack, mode="r")[:, :M]  # [K, M, M + 1]
        R, u = top[..., :M], top[..., M]  # [K, M, M], [K, M]
    # One triangular inversion serves the mean and the covariance (one LAPACK call, see _after).
    R_inv = solve_triangular(R, jnp.broadcast_to(jnp.eye(M, dtype=Y.dtype), R.shape), lower=False)
    z = jnp.einsum("...mn,...n->...m", R_inv, u)  # [K, M]; R_inv shared or per trajectory
    mu = promp.mu_w + z @ L.T
    # Sigma_k = L B^-1 L^T = V V^T with V = L R^-1.
    V = L @ R_inv
    return mu, V


@jax.jit
@at_precision("em")
def posterior(promp: ProMP, Y: Array, c: Array | None = None) -> tuple[Array, Array]:
    """E-step: p(w | Y^k) = N(mu_k, Sigma_k) for each trajectory (eqs 2-3, square-root information form).

    Y [K, T, D]; c [K, T] scales each observation's precision (noise Sigma_y / c_kt; None or all
    ones is the paper's E-step) -> (mu_k [K, M], Sigma_k [K, M, M]).
    """
    mu, V = _posterior_factors(promp, Y, c)
    Sigma = V @ jnp.swapaxes(V, -1, -2)
    return mu, jnp.broadcast_to(Sigma, (Y.shape[0],) + Sigma.shape[-2:])


# --------------------------------------------------------------------------- M-step (eqs 5-7)


@functools.partial(jax.jit, static_argnames="estep")
@at_precision("em")
def em_step(
    promp: ProMP,
    Y: Array,
    delta: Array,
    estep: str = "trajectory",
    min_var: float = 1e-8,
) -> ProMP:
    """One EM iteration (eqs 2, 3, 5, 6, 7). Y [K, T, D], delta [K, T] (non-negative) -> ProMP.

    estep: "trajectory" (paper as printed) or "weighted" (delta also scales the E-step
    likelihood); see the module docstring. min_var: eigenvalue floor of Sigma_w and Sigma_y.
    If sum(delta) == 0 there is nothing to fit and promp is returned unchanged.
    """
    c = _estep_weights(delta, estep)
    K, _, D = Y.shape
    F = promp.phi.shape[-1]
    w_k = jnp.sum(delta, axis=1)  # [K]: eqs 5-6 see only these
    # Data of zero weight must not reach the sums, even as 0 * NaN (diverged rollouts): a
    # trajectory with w_k = 0 is dropped, and so is an observation with c_kt = 0.
    used = (w_k > 0)[:, None] if c is None else (c > 0) & (w_k > 0)[:, None]
    Y = jnp.where(used[..., None], Y, 0.0)
    mu_k, V = _posterior_factors(promp, Y, c)
    total = jnp.sum(w_k)
    ok = total > 0
    inv_total = 1.0 / jnp.where(ok, total, 1.0)

    # eq 5
    mu_w = (w_k @ mu_k) * inv_total
    # eq 6: posterior covariances plus the spread of the posterior means around the new mean
    dmu = mu_k - mu_w
    spread = jnp.einsum("k,km,kn->mn", w_k, dmu, dmu)
    if V.ndim == 2:  # shared Sigma_k: sum_k w_k Sigma_k = (sum w) Sigma
        Sigma_post = V @ V.T
        post_sum = total * Sigma_post
    else:
        Sigma_post = V @ jnp.swapaxes(V, -1, -2)  # [K, M, M]
        post_sum = jnp.einsum("k,kmn->mn", w_k, Sigma_post)
    Sigma_w = (post_sum + spread) * inv_total

    # eq 7. sum_kt delta_kt Psi_t^T Sigma_k Psi_t has (d, e) entry <Sigma_k^(d,e), G^delta_k> with
    # G^delta_k = sum_t delta_kt phi_t phi_t^T, so the [K, T, D, D] blocks are never formed.
    if V.ndim == 2:
        G_delta = jnp.einsum("t,tf,tg->fg", jnp.sum(delta, axis=0), promp.phi, promp.phi)
        quad = jnp.einsum("dfeg,fg->de", Sigma_post.reshape(D, F, D, F), G_delta)
    else:
        G_delta = jnp.einsum("kt,tf,tg->kfg", delta, promp.phi, promp.phi)
        quad = jnp.einsum("kdfeg,kfg->de", Sigma_post.reshape(K, D, F, D, F), G_delta)
    r = Y - trajectories(mu_k, promp.phi)  # [K, T, D]
    outer = jnp.einsum("kt,ktd,kte->de", delta, r, r)
    Sigma_y = (quad + outer) * inv_total

    Sigma_w = make_spd(Sigma_w, min_var)
    Sigma_y = make_spd(_after(Sigma_y, Sigma_w), min_var)  # one eigh after the other (_after)
    new = promp._replace(mu_w=mu_w, Sigma_w=Sigma_w, Sigma_y=Sigma_y)
    return jax.tree_util.tree_map(lambda a, b: jnp.where(ok, a, b), new, promp)


@functools.partial(jax.jit, static_argnames=("n_iter", "estep"))
@at_precision("em")
def em_fit(
    promp: ProMP,
    Y: Array,
    delta: Array,
    n_iter: int,
    estep: str = "trajectory",
    min_var: float = 1e-8,
) -> ProMP:
    """n_iter EM iterations on fixed data (lax.scan over em_step). Y [K, T, D], delta [K, T] -> ProMP.

    The reference reward-weighted EM [6] is em_fit(promp, Y, reward_weighted_delta(d, T), n_iter).
    """
    _check_estep(estep)

    def body(p, _):
        return em_step(p, Y, delta, estep, min_var), None

    out, _ = jax.lax.scan(body, promp, None, length=n_iter)
    return out
