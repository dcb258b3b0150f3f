"""What the per-timestep MI variants share: which timesteps count as informative, e_t in [0, 1]."""
from __future__ import annotations

import dataclasses

from jax import Array

from mjx_mips import weighting
from mjx_mips.methods._em import EMMethod, EMParams
from mjx_mips.methods.base import Batch, SearchState
from mjx_mips.promp import ProMP
from mjx_mips.validation import ConfigError, boolean, choice, number, open_fraction, setting

RELEVANCES = ("mi", "eta")


@dataclasses.dataclass(frozen=True)
class RelevanceParams(EMParams):
    """EM settings plus how e_t is read off the batch's MI profile (`weighting.timestep_relevance`)."""

    relevance: str = setting("mi", "e_t from: mi (MI_t alone) | eta (eq 1: trace Cov(y_t) * MI_t)",
                             choice(RELEVANCES), variant=True)
    debias: bool = setting(True, "subtract the MI an uninformative timestep reads (plug-in bias) before normalising", boolean)


def relevance_score(params: RelevanceParams, batch: Batch) -> Array:
    """This batch's unnormalised score s_t [T] (`weighting.relevance_score`)."""
    trace_cov = weighting.timestep_trace_cov(batch.Y, batch.valid) if params.relevance == "eta" else None
    return weighting.relevance_score(batch.mi_t, trace_cov, batch.mi_floor if params.debias else 0.0)


def relevance(params: RelevanceParams, batch: Batch) -> Array:
    """e_t [T] of this batch: its score relative to the batch's most telling timestep."""
    return weighting.normalised(relevance_score(params, batch))


def relevance_metrics(e: Array) -> dict:
    """How much of the trajectory counts as informative, and where it peaks."""
    import jax.numpy as jnp

    return {"relevance_mean": jnp.mean(e), "relevance_argmax_phase": jnp.argmax(e) / (e.shape[0] - 1)}


MEMORIES = ("max", "test", "none")


@dataclasses.dataclass(frozen=True)
class RememberedParams(RelevanceParams):
    """RelevanceParams plus how e_t outlives its batch (the methods whose state keeps a memory)."""

    memory: str = setting("max", "e_t from: max (the running maximum of each timestep's score over the "
                          "iterations so far, normalised by its peak) | test (each batch's evidence against the MI's "
                          "null, remembered with a half-life) | none (this batch's alone)",
                          choice(MEMORIES), variant=True)
    alpha: float = setting(0.05, "memory=test: the test's false-positive rate per batch, over all its timesteps "
                           "together", open_fraction)
    half_life: float = setting(10.0, "memory=test: iterations in which a timestep's remembered evidence halves "
                               "while it tells no more", number(positive=True))

    def __post_init__(self):
        super().__post_init__()
        if self.memory == "test" and self.relevance == "eta":
            raise ConfigError("relevance", self.relevance, "memory=test tests the MI itself: use relevance=mi with it")

    @property
    def needs_null(self) -> bool:
        """Whether e_t needs the batch's null profile (`Batch.mi_null`)."""
        return self.memory == "test"


def decay(params: RememberedParams):
    """The factor by which a timestep's remembered evidence falls per batch (memory=test)."""
    return 0.5 ** (1.0 / params.half_life)


def remembered_relevance(params: RememberedParams, memory: Array, batch: Batch) -> tuple[Array, Array]:
    """(the new memory [T], e_t [T]) from the old memory (zeros before the first batch) and this batch.

    memory=max: the memory is the running maximum of the score s_t (`weighting.relevance_score`),
    e_t the memory relative to its peak. MI(y_t; R) of one batch falls once a target is learned (its
    values then vary too little to move the reward); the running maximum makes e_t a property of the
    task as learned so far: it rises in the first batch in which a new target counts and never falls.

    memory=test: the evidence r_t of this batch (`weighting.evidence`: MI_t's excess over what the
    estimator reads on this batch without information, in units of the excess the test at
    false-positive rate alpha needs; r_t > 1 is "telling"), remembered as a running maximum that
    halves every half_life batches, memory = max(r_t, decay * memory), and e_t = min(memory / 2, 1):
    e_t >= 0.5 where the remembered evidence passes the test. A timestep that tells strongly once
    stays relevant for half_life * log2(r) batches after it stops telling (a via-point found with
    r = 4: 2 half-lives), one that only just passed the test (most false positives) for one batch;
    a new target counts in the first batch in which it tells, whatever the others' strength.

    memory=none: this batch's score relative to its own peak.
    """
    import jax.numpy as jnp

    if params.memory == "test":
        r = weighting.evidence(batch.mi_t, batch.mi_null, params.alpha).astype(memory.dtype)
        memory = jnp.maximum(r, decay(params) * memory)
        return memory, relevance_of_memory(params, memory)
    score = relevance_score(params, batch)
    memory = jnp.maximum(memory, score) if params.memory == "max" else score
    return memory, weighting.normalised(memory)


def relevance_of_memory(params: RememberedParams, memory: Array) -> Array:
    """e_t [T] of a remembered memory [T] (a state's `inner`), as `remembered_relevance` returns it."""
    import jax.numpy as jnp

    return jnp.minimum(0.5 * memory, 1.0) if params.memory == "test" else weighting.normalised(memory)


class RememberingEM(EMMethod):
    """Base of the methods that move the reference's EM fit of the batch (delta_kt = d_k) into the
    current distribution by a remembered relevance (mi_em_cond, mi_em_mix): SearchState.inner is
    the running maximum of the score s_t [T], zeros at the start. Subclasses define `update`."""

    def init(self, promp: ProMP) -> SearchState:
        import jax.numpy as jnp

        state = super().init(promp)
        return state._replace(inner=jnp.zeros(promp.n_steps, promp.mu_w.dtype))

    def delta(self, batch: Batch, d: Array) -> tuple[Array, dict]:
        """The reference's: the fit the current distribution moves towards."""
        return weighting.reward_weighted_delta(d, batch.Y.shape[1]), {}
