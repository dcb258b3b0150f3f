"""mi_em: the paper's method. REPS weights d_k, MI weights eta_t, delta_kt = eta_t d_k, weighted EM.

    eta_t   = trace(Cov_k y_t^k) * MI(y_t; R)     (eq 1; MI_t measured by the search, Batch.mi_t)
    d_k     = REPS(R)                              (softmax(R / eta) at KL(d || uniform) = epsilon)
    delta   = eta_t d_k                            -> EM (eqs 2-7), `estep` trajectory | weighted

With the printed ("trajectory") E-step the sums over t factor out of eqs 5-6, so mu_w and Sigma_w
equal the reference method's (reward_em); only Sigma_y sees eta_t (docs/method.md).
"""
from __future__ import annotations

import dataclasses
from typing import ClassVar

from mjx_mips import em, reps
from mjx_mips.methods._em import EMParams, em_update, reps_weights
from mjx_mips.methods.base import Batch, Method, SearchState


@dataclasses.dataclass(frozen=True)
class MIEM(Method):
    name: ClassVar[str] = "mi_em"
    Params: ClassVar[type] = EMParams

    def tell(self, state: SearchState, batch: Batch) -> tuple[SearchState, dict]:
        d, info = reps_weights(self.params, batch.returns, batch.valid)
        eta_t = em.timestep_trace_cov(batch.Y, batch.valid) * batch.mi_t
        delta = em.delta_from_eta(d, eta_t, batch.valid)
        new = em_update(self.params, state, batch.Y, delta)
        return new, info | {"kl": reps.kl_to_uniform(d, batch.valid)}
