"""mi_em_cond: the reference's fit where the reward looks, the current distribution's conditional elsewhere.

With the reference method's EM fit of the batch (delta_kt = d_k, REPS weights) and the relevant
timesteps {t : e_t >= threshold} (e_t remembered over the iterations, `_relevance.py`):

    new = promp.keep_conditional(current, fit, relevant)     (Jeffrey's rule)

The trajectory distribution at the relevant timesteps becomes the fit's, and everything that does
not move them keeps the current distribution's conditional given them, so the exploration of the
timesteps the reward has not looked at so far is kept exactly where the current distribution has
no correlation with the relevant ones, and nothing leaks into the relevant ones: a weight that
carries a few percent of a via-point's value is moved with it, which no per-weight or
per-timestep mixing does (mi_em_mix, mi_em_blend). With no relevant timestep the distribution
is kept, with every weight direction relevant it is the reference's update, bitwise.

State: `SearchState.inner` is the running maximum of the relevance score s_t [T].
"""
from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax.numpy as jnp
from jax import Array

from mjx_mips.methods._relevance import RememberedParams, RememberingEM, relevance_metrics, remembered_relevance
from mjx_mips.methods.base import Batch, SearchState, apply_floor
from mjx_mips.promp import keep_conditional
from mjx_mips.validation import fraction, number, setting


@dataclasses.dataclass(frozen=True)
class CondParams(RememberedParams):
    threshold: float = setting(0.5, "a timestep is relevant where its e_t is at least this", fraction)
    tol: float = setting(0.01, "a weight direction is relevant where its singular value over the relevant "
                         "timesteps is at least this times the largest", number(positive=True))


@dataclasses.dataclass(frozen=True)
class MIEMCond(RememberingEM):
    name: ClassVar[str] = "mi_em_cond"
    Params: ClassVar[type] = CondParams

    def update(self, state: SearchState, batch: Batch, d: Array) -> tuple[SearchState, dict]:
        fit, _ = super().update(state, batch, d)
        memory, e_t = remembered_relevance(self.params, state.inner, batch)
        relevant = e_t >= self.params.threshold
        promp, formed = keep_conditional(state.promp, fit.promp, relevant, self.params.tol)
        promp = promp._replace(Sigma_w=apply_floor(promp.Sigma_w, state.floor_var))
        info = (relevance_metrics(e_t) | {"relevance_end": e_t[-1], "relevant_share": jnp.mean(relevant.astype(e_t.dtype))}
                | {"cond_widened": formed.widened, "cond_correlation": formed.correlation, "cond_fallback": formed.fallback})
        return SearchState(promp, state.floor_var, memory), info
