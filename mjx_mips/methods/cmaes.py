"""cmaes: CMA-ES (evosax's implementation) over the ProMP weights: the cma_es row of the evosax
strategy table (methods/evosax_es.py), under its own name and with its own one knob.

CMA-ES works in scaled coordinates x = (w - mu0) / s0, with mu0 and s0 the initial ProMP's mean
and per-weight std: its initial search distribution is then N(0, I), CMA-ES's own starting
point, and `min_std` is directly a floor on its step size. The ProMP of the state is CMA-ES's
distribution mapped back (mu_w = mu0 + s0 m, Sigma_w = sigma^2 s0 C s0).
"""
from __future__ import annotations

import dataclasses
from typing import ClassVar

from mjx_mips.methods.base import Params
from mjx_mips.methods.evosax_es import EvosaxES, ScaledState
from mjx_mips.validation import number, setting


@dataclasses.dataclass(frozen=True)
class CMAESParams(Params):
    std_init: float = setting(1.0, "initial step size, in units of the initial ProMP's std of each weight", number(positive=True))
    strategy: ClassVar[str] = "cma_es"  # the row of evosax_es's table; not a setting
    learning_rate: ClassVar[None] = None


CMAState = ScaledState  # evosax's CMA-ES state in scaled coordinates x = (w - mu0) / s0, mu0 [M], s0 [M]


@dataclasses.dataclass(frozen=True)
class CMAES(EvosaxES):
    name: ClassVar[str] = "cmaes"
    Params: ClassVar[type] = CMAESParams
    keeps_initial_promp: ClassVar[bool] = True

    def _info(self, es_state, cov) -> dict:
        return {"cma_step": es_state.std}  # CMA-ES's global step size sigma, as its runs have logged it
