"""What the per-timestep MI variants share: which timesteps count as informative, e_t in [0, 1]."""
from __future__ import annotations

import dataclasses

from jax import Array

from mjx_mips import weighting
from mjx_mips.methods._em import EMParams
from mjx_mips.methods.base import Batch
from mjx_mips.validation import boolean, choice, setting

RELEVANCES = ("mi", "eta")


@dataclasses.dataclass(frozen=True)
class RelevanceParams(EMParams):
    """EM settings plus how e_t is read off the batch's MI profile (`weighting.timestep_relevance`)."""

    relevance: str = setting("mi", "e_t from: mi (MI_t alone) | eta (eq 1: trace Cov(y_t) * MI_t)",
                             choice(RELEVANCES), variant=True)
    debias: bool = setting(True, "subtract the MI an uninformative timestep reads (plug-in bias) before normalising", boolean)


def relevance(params: RelevanceParams, batch: Batch) -> Array:
    """e_t [T] of this batch."""
    trace_cov = weighting.timestep_trace_cov(batch.Y, batch.valid) if params.relevance == "eta" else None
    return weighting.timestep_relevance(batch.mi_t, trace_cov, batch.mi_floor if params.debias else 0.0)


def relevance_metrics(e: Array) -> dict:
    """How much of the trajectory counts as informative, and where it peaks."""
    import jax.numpy as jnp

    return {"relevance_mean": jnp.mean(e), "relevance_argmax_phase": jnp.argmax(e) / (e.shape[0] - 1)}
