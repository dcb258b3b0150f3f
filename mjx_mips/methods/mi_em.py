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

from jax import Array

from mjx_mips import weighting
from mjx_mips.methods._em import EMMethod, EMParams
from mjx_mips.methods.base import Batch


@dataclasses.dataclass(frozen=True)
class MIEM(EMMethod):
    name: ClassVar[str] = "mi_em"
    Params: ClassVar[type] = EMParams

    def delta(self, batch: Batch, d: Array) -> tuple[Array, dict]:
        eta_t = weighting.eta(batch.Y, batch.mi_t, batch.valid)
        return weighting.delta_from_eta(d, eta_t, batch.valid), {}
