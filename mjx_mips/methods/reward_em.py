"""reward_em: the reference method [6]. The same EM as mi_em with delta_kt = d_k at every timestep.

d_k are REPS weights (weights="reps", as mi_em uses) or proportional to the reward above the
worst valid one (weights="reward": the paper's "r = d" for [6]).
"""
from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax.numpy as jnp
from jax import Array

from mjx_mips import weighting
from mjx_mips.methods._em import EMMethod, EMParams
from mjx_mips.methods.base import Batch
from mjx_mips.validation import choice, setting

WEIGHTINGS = ("reps", "reward")


@dataclasses.dataclass(frozen=True)
class RewardEMParams(EMParams):
    weights: str = setting("reps", "per-trajectory weights d_k: reps | reward (the paper's r = d)",
                           choice(WEIGHTINGS), variant=True)


def reward_proportional_weights(R: Array, valid: Array) -> Array:
    """Per-trajectory weights proportional to the reward above the worst valid one. -> d [K].

    The paper's "r = d" for [6]: rewards here are negative costs, so they are shifted to be
    non-negative; equal rewards give uniform weights.
    """
    R_min = jnp.min(jnp.where(valid, R, jnp.inf))
    shifted = jnp.where(valid, R - R_min, 0.0)
    total = jnp.sum(shifted)
    uniform = valid / jnp.maximum(jnp.sum(valid), 1)
    return jnp.where(total > 0, shifted / jnp.where(total > 0, total, 1.0), uniform)


@dataclasses.dataclass(frozen=True)
class RewardEM(EMMethod):
    name: ClassVar[str] = "reward_em"
    Params: ClassVar[type] = RewardEMParams

    def trajectory_weights(self, batch: Batch) -> tuple[Array, dict]:
        if self.params.weights == "reward":
            return reward_proportional_weights(batch.returns, batch.valid), {}
        return super().trajectory_weights(batch)

    def delta(self, batch: Batch, d: Array) -> tuple[Array, dict]:
        return weighting.reward_weighted_delta(d, batch.Y.shape[1]), {}
