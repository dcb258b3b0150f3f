"""What the EM-based methods share: their settings and the update N(mu_w, Sigma_w) <- EM fit.

The methods differ only in the importance delta [K, T] they give each observation y_t^k
(`mjx_mips.em` documents the EM itself, eqs 2-7).
"""
from __future__ import annotations

import dataclasses

from jax import Array

from mjx_mips import em, reps
from mjx_mips.linalg import make_spd
from mjx_mips.methods.base import Params, SearchState, apply_floor
from mjx_mips.validation import choice, integer, number, setting


@dataclasses.dataclass(frozen=True)
class EMParams(Params):
    """Settings of the EM methods."""

    epsilon: float = setting(0.5, "REPS KL bound (nats)", number(positive=True))
    estep: str = setting("trajectory", "E-step: trajectory (as printed) | weighted (delta scales the likelihood)",
                         choice(em.ESTEPS), variant=True)
    em_iters: int = setting(1, "EM iterations per policy update", integer(1))
    min_obs_std: float = setting(1e-3, "floor of the EM's observation-noise std (trajectory units)", number(positive=True))


def reps_weights(params: EMParams, R: Array, valid: Array) -> tuple[Array, dict]:
    """REPS weights d [K] of the returns R [K] under the KL bound epsilon, and their metrics."""
    d, eta = reps.reps_weights(R, params.epsilon, mask=valid)
    return d, {"reps_eta": eta}


def em_update(params: EMParams, state: SearchState, Y: Array, delta: Array) -> SearchState:
    """Fit the search distribution to Y [K, T, D] with importances delta [K, T] (em_iters EM
    iterations from the current one), then floor Sigma_y (min_obs_std) and diag(Sigma_w)."""
    promp = em.em_fit(state.promp, Y, delta, params.em_iters, params.estep)
    Sigma_y = make_spd(promp.Sigma_y, min_eig=params.min_obs_std**2)
    Sigma_w = apply_floor(promp.Sigma_w, state.floor_var)
    return state._replace(promp=promp._replace(Sigma_w=Sigma_w, Sigma_y=Sigma_y))
