"""mi_em_mix: move each weight towards the REPS-weighted fit by the relevance of its basis function.

With the reference method's EM fit of the batch (delta_kt = d_k, REPS weights) and e_w in [0, 1]
the relevance of weight w (`weighting.weight_relevance`: e_t averaged over that basis function's
support):

    mu_w    <- e_w mu_fit + (1 - e_w) mu_cur
    Sigma_w <- A Sigma_fit A + B Sigma_cur B,     A = diag(sqrt(e_w)), B = diag(sqrt(1 - e_w))

(`promp.mix_per_weight`). Nothing is projected: a weight whose basis function covers timesteps
that never told about the reward (e_w = 0) keeps its mean and variance exactly, so the search
keeps exploring there; where they did (e_w = 1) the update is the reference's, bitwise.

Relevance that survives convergence. MI(y_t; R) of one batch falls once a target is learned (its
values then vary too little to move the reward), so a relevance read off the current batch alone
would let a learned via-point drift again. With `memory=max` the method keeps, per timestep, the
largest debiased score s_t (`weighting.relevance_score`) seen in any batch so far, and e_t is that
running maximum relative to its peak over t: a property of the task as learned so far, which
rises at once where a new target starts to count and never falls. `memory=none` reads the batch
alone. `relevance=constant` replaces e by `e_const` at every weight: the same mixing without MI,
the control that tells what the MI adds to a damped, exploration-keeping update.

State: `SearchState.inner` is the running maximum of s_t [T] (zeros at the start).
"""
from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax.numpy as jnp
from jax import Array

from mjx_mips import weighting
from mjx_mips.methods._relevance import RememberedParams, RememberingEM, relevance_metrics, remembered_relevance
from mjx_mips.methods.base import Batch, SearchState, apply_floor
from mjx_mips.promp import mix_per_weight
from mjx_mips.validation import choice, fraction, setting

SOURCES = ("mi", "eta", "constant")


@dataclasses.dataclass(frozen=True)
class MixParams(RememberedParams):
    relevance: str = setting("mi", "e_t from: mi (MI_t alone) | eta (eq 1: trace Cov(y_t) * MI_t) | "
                             "constant (e_const at every weight: the mixing without MI)", choice(SOURCES), variant=True)
    e_const: float = setting(0.5, "every weight's e with relevance=constant", fraction)
    per_weight: str = setting("mean", "a weight's e from e_t: mean (averaged over its basis function's support, "
                           "weighted by its activation) | max (the largest e_t where its activation is at least "
                           "5% of its peak)", choice(weighting.WEIGHT_RELEVANCES), variant=True)


@dataclasses.dataclass(frozen=True)
class MIEMMix(RememberingEM):
    name: ClassVar[str] = "mi_em_mix"
    Params: ClassVar[type] = MixParams

    def timestep_relevance(self, memory: Array, batch: Batch) -> tuple[Array, Array]:
        """(the new memory [T], e_t [T]) from the old memory and this batch."""
        if self.params.relevance == "constant":
            return memory, jnp.full(memory.shape, self.params.e_const, memory.dtype)
        return remembered_relevance(self.params, memory, batch)

    def update(self, state: SearchState, batch: Batch, d: Array) -> tuple[SearchState, dict]:
        fit, _ = super().update(state, batch, d)
        memory, e_t = self.timestep_relevance(state.inner, batch)
        if self.params.relevance == "constant":  # exactly e_const (an average over the basis is not, in floats)
            e_w = jnp.full(state.promp.mu_w.shape, self.params.e_const, state.promp.mu_w.dtype)
        else:
            e_w = weighting.weight_relevance(e_t, state.promp.phi, state.promp.n_dims, self.params.per_weight)
        promp = mix_per_weight(state.promp, fit.promp, e_w)
        promp = promp._replace(Sigma_w=apply_floor(promp.Sigma_w, state.floor_var))
        return SearchState(promp, state.floor_var, memory), relevance_metrics(e_t) | {"relevance_end": e_t[-1]}
