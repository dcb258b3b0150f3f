"""mi_em_tempered: per-timestep tempered REPS weights in the weighted E-step.

With e_t in [0, 1] the relevance of timestep t (`_relevance.py`) and d_k the REPS weights,

    d_kt = d_k^(e_t) / sum_j d_j^(e_t)          uniform where e_t = 0, REPS where e_t = 1
    delta_kt = d_kt                              -> EM with the weighted E-step (estep=weighted)

so each trajectory's responsibility differs from timestep to timestep: where the values carry no
information about the reward every sample counts alike, as they do for a plain ML fit, and the
search keeps the spread it had there; where they do, the samples count by their reward.
"""
from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax
import jax.numpy as jnp
from jax import Array

from mjx_mips import em
from mjx_mips.methods._em import EMMethod
from mjx_mips.methods._relevance import RelevanceParams, relevance, relevance_metrics
from mjx_mips.methods.base import Batch
from mjx_mips.validation import choice, setting


@dataclasses.dataclass(frozen=True)
class TemperedParams(RelevanceParams):
    estep: str = setting("weighted", "E-step: weighted (delta scales the likelihood) | trajectory (as printed)",
                         choice(em.ESTEPS), variant=True)


def tempered_weights(d: Array, e: Array, valid: Array) -> Array:
    """d_kt proportional to d_k^(e_t), normalised over the valid samples. d [K], e [T] -> [K, T]."""
    log_d = jnp.log(jnp.maximum(d, jnp.finfo(d.dtype).tiny))  # a valid weight that underflowed counts as tiny
    z = jnp.where(valid[:, None], e[None, :] * log_d[:, None], -jnp.inf)
    return jax.nn.softmax(z, axis=0)


@dataclasses.dataclass(frozen=True)
class MIEMTempered(EMMethod):
    name: ClassVar[str] = "mi_em_tempered"
    Params: ClassVar[type] = TemperedParams

    def delta(self, batch: Batch, d: Array) -> tuple[Array, dict]:
        e = relevance(self.params, batch)
        return tempered_weights(d, e, batch.valid), relevance_metrics(e)
