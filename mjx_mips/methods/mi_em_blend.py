"""mi_em_blend: move each timestep's marginal towards the REPS-weighted fit by its relevance.

With e_t in [0, 1] the relevance of timestep t (`_relevance.py`):

    reference = the reference method's EM fit (delta_kt = d_k, REPS weights)
    new       = promp.blend_per_timestep(current, reference, e)

In trajectory space the new marginal at t is the current one moved towards the reference's by
e_t, mean and covariance; the new weight distribution is the Gaussian whose trajectories are
these, projected through the basis by least squares. Where the values carry no information about
the reward (e_t = 0) the search distribution is kept as it was, exploration included; where they
do (e_t = 1) it is the reference's update.
"""
from __future__ import annotations

import dataclasses
from typing import ClassVar

from jax import Array

from mjx_mips import weighting
from mjx_mips.methods._em import EMMethod
from mjx_mips.methods._relevance import RelevanceParams, relevance, relevance_metrics
from mjx_mips.methods.base import Batch, SearchState, apply_floor
from mjx_mips.promp import blend_per_timestep


@dataclasses.dataclass(frozen=True)
class MIEMBlend(EMMethod):
    name: ClassVar[str] = "mi_em_blend"
    Params: ClassVar[type] = RelevanceParams

    def delta(self, batch: Batch, d: Array) -> tuple[Array, dict]:
        """The reference's (the fit the marginals move towards)."""
        return weighting.reward_weighted_delta(d, batch.Y.shape[1]), {}

    def update(self, state: SearchState, batch: Batch, d: Array) -> tuple[SearchState, dict]:
        reference, _ = super().update(state, batch, d)
        e = relevance(self.params, batch)
        promp = blend_per_timestep(state.promp, reference.promp, e)
        promp = promp._replace(Sigma_w=apply_floor(promp.Sigma_w, state.floor_var))
        return state._replace(promp=promp), relevance_metrics(e)
