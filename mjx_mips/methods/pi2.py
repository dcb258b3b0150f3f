"""pi2: Policy Improvement with Path Integrals (Theodorou et al. 2010) over ProMP weights.

Per-timestep probabilities from the cost-to-go, P_kt = softmax_k(-h S_kt normalised), a
time-and-activation weighted mean update, and the covariance as the P_k0-weighted scatter of the
samples around the new mean (PI^BB / PoWER; see `pi2_update` for why not PI2-CMA's old mean).
"""
from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax
import jax.numpy as jnp
from jax import Array

from mjx_mips import reps
from mjx_mips.linalg import make_spd
from mjx_mips.methods.base import Batch, Method, Params, SearchState, apply_floor
from mjx_mips.promp import ProMP
from mjx_mips.validation import number, setting


@dataclasses.dataclass(frozen=True)
class PI2Params(Params):
    h: float = setting(10.0, "temperature of the cost-to-go softmax (costs normalised to [0, 1])", number(positive=True))


def pi2_probabilities(rewards: Array, valid: Array, h: float) -> Array:
    """PI2 probabilities of each sample at each timestep. rewards [K, T] -> P [K, T], sum_k P = 1.

    Cost-to-go S_kt = -sum_{t' >= t} r_kt'; P_kt = softmax_k(-h (S_kt - min_k S) / (max_k S - min_k S)).
    """
    S = -jnp.flip(jnp.cumsum(jnp.flip(jnp.where(valid[:, None], rewards, 0.0), 1), 1), 1)
    S_min = jnp.min(jnp.where(valid[:, None], S, jnp.inf), axis=0)
    S_max = jnp.max(jnp.where(valid[:, None], S, -jnp.inf), axis=0)
    z = -h * (S - S_min) / jnp.maximum(S_max - S_min, 1e-12)
    z = jnp.where(valid[:, None], z, -jnp.inf)
    return jax.nn.softmax(z, axis=0)


def pi2_update(promp: ProMP, W: Array, P: Array) -> tuple[Array, Array]:
    """PI2 mean update and a probability-weighted covariance. W [K, M], P [K, T] -> (mu_w [M], Sigma_w [M, M]).

    Per timestep the probability-weighted perturbation dtheta_t = sum_k P_kt eps_k; each weight
    then averages dtheta_t over time, weighted by the steps left (T - t) times its basis
    activation phi_t[f] (Theodorou et al. 2010, eq. for the DMP case). The covariance is the
    P_k0-weighted (full cost-to-go) scatter of the samples around the *new* mean, as in PI^BB /
    PoWER. PI2-CMA's scatter around the old mean adds the mean shift to the covariance; with
    PI2's always-sharp probabilities (h applies to costs normalised to [0, 1]) that feeds back
    (a larger covariance, a noisier mean step, a larger covariance) and diverged here, in the
    directions that leave the reward unchanged.
    """
    T, F = promp.phi.shape
    eps = W - promp.mu_w  # [K, M]
    D = eps.shape[1] // F
    dtheta_t = jnp.einsum("kt,kdf->tdf", P, eps.reshape(-1, D, F))
    time_w = (T - jnp.arange(T))[:, None] * promp.phi  # [T, F]
    dtheta = jnp.einsum("tf,tdf->df", time_w, dtheta_t) / jnp.sum(time_w, axis=0)
    mu_w = promp.mu_w + dtheta.reshape(-1)
    spread = W - mu_w
    Sigma_w = jnp.einsum("k,ki,kj->ij", P[:, 0], spread, spread)
    return mu_w, make_spd(Sigma_w)


@dataclasses.dataclass(frozen=True)
class PI2(Method):
    name: ClassVar[str] = "pi2"
    Params: ClassVar[type] = PI2Params

    def tell(self, state: SearchState, batch: Batch) -> tuple[SearchState, dict]:
        P = pi2_probabilities(batch.rewards, batch.valid, self.params.h)
        mu_w, Sigma_w = pi2_update(state.promp, batch.W, P)
        promp = state.promp._replace(mu_w=mu_w, Sigma_w=apply_floor(Sigma_w, state.floor_var))
        return state._replace(promp=promp), {"kl": reps.kl_to_uniform(P[:, 0], batch.valid)}
