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

from mjx_mips import em, reps
from mjx_mips.methods._em import em_update, reps_weights
from mjx_mips.methods._relevance import RelevanceParams, relevance, relevance_metrics
from mjx_mips.methods.base import Batch, Method, SearchState, apply_floor
from mjx_mips.promp import blend_per_timestep


@dataclasses.dataclass(frozen=True)
class MIEMBlend(Method):
    name: ClassVar[str] = "mi_em_blend"
    Params: ClassVar[type] = RelevanceParams

    def tell(self, state: SearchState, batch: Batch) -> tuple[SearchState, dict]:
        d, info = reps_weights(self.params, batch.returns, batch.valid)
        reference = em_update(self.params, state, batch.Y, em.reward_weighted_delta(d, batch.Y.shape[1]))
        e = relevance(self.params, batch)
        promp = blend_per_timestep(state.promp, reference.promp, e)
        promp = promp._replace(Sigma_w=apply_floor(promp.Sigma_w, state.floor_var))
        return state._replace(promp=promp), info | relevance_metrics(e) | {"kl": reps.kl_to_uniform(d, batch.valid)}
