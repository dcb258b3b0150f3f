"""The EM methods' template: one `tell`, whose varying part is how delta is made (as evosax's
`tell` -> `_tell`).

    tell(state, batch):
        d, info   = self.trajectory_weights(batch)     REPS weights d_k of the returns (default)
        new, more = self.update(state, batch, d)        EM fit with delta = self.delta(batch, d)
        -> new, info | more | {"kl": KL(d || uniform)}

A method defines `delta` (the importance [K, T] of each observation y_t^k; `mjx_mips.weighting`
holds eq 1 and the reference's), and overrides `trajectory_weights` or `update` only where it
differs (reward_em's reward-proportional d_k; mi_em_blend, which blends the fit into the current
distribution). `mjx_mips.em` documents the EM itself (eqs 2-7).
"""
from __future__ import annotations

import abc
import dataclasses

from jax import Array

from mjx_mips import em, reps
from mjx_mips.linalg import make_spd
from mjx_mips.methods.base import Batch, Method, Params, SearchState, apply_floor
from mjx_mips.validation import choice, integer, number, setting


@dataclasses.dataclass(frozen=True)
class EMParams(Params):
    """Settings of the EM methods."""

    epsilon: float = setting(0.5, "REPS KL bound (nats)", number(positive=True))
    estep: str = setting("trajectory", "E-step: trajectory (as printed) | weighted (delta scales the likelihood)",
                         choice(em.ESTEPS), variant=True)
    em_iters: int = setting(1, "EM iterations per policy update", integer(1))
    min_obs_std: float = setting(1e-3, "floor of the EM's observation-noise std (trajectory units)", number(positive=True))


def em_update(params: EMParams, state: SearchState, Y: Array, delta: Array) -> SearchState:
    """Fit the search distribution to Y [K, T, D] with importances delta [K, T] (em_iters EM
    iterations from the current one), then floor Sigma_y (min_obs_std) and diag(Sigma_w)."""
    promp = em.em_fit(state.promp, Y, delta, params.em_iters, params.estep)
    Sigma_y = make_spd(promp.Sigma_y, min_eig=params.min_obs_std**2)
    Sigma_w = apply_floor(promp.Sigma_w, state.floor_var)
    return state._replace(promp=promp._replace(Sigma_w=Sigma_w, Sigma_y=Sigma_y))


@dataclasses.dataclass(frozen=True)
class EMMethod(Method):
    """Base of the EM methods (see the module docstring). Params: EMParams or a subclass."""

    def trajectory_weights(self, batch: Batch) -> tuple[Array, dict]:
        """Per-trajectory weights d [K] (REPS under the KL bound epsilon) and their metrics."""
        d, eta = reps.reps_weights(batch.returns, self.params.epsilon, mask=batch.valid)
        return d, {"reps_eta": eta}

    @abc.abstractmethod
    def delta(self, batch: Batch, d: Array) -> tuple[Array, dict]:
        """The importance of each observation, delta [K, T], and its metrics (each EM method's own)."""

    def update(self, state: SearchState, batch: Batch, d: Array) -> tuple[SearchState, dict]:
        """The new state from the EM fit with this method's delta."""
        delta, info = self.delta(batch, d)
        return em_update(self.params, state, batch.Y, delta), info

    def tell(self, state: SearchState, batch: Batch) -> tuple[SearchState, dict]:
        d, info = self.trajectory_weights(batch)
        new, more = self.update(state, batch, d)
        return new, info | more | {"kl": reps.kl_to_uniform(d, batch.valid)}
