"""synthetic: the paper's proof of concept (its Fig. 1). No physics: the rollout of a weight
vector is its desired 1-D trajectory itself (q = y, ee = (y, 0, 0)).

Data (`sample_dataset`): T = 100 points on phase z in [0, 1],

    y_k(z) = sin(pi z) + s(z) g_k(z) + NOISE_STD e_kz,
    s(z)^2 = BASE_STD^2 + BUMP_STD^2 (b(z; 0.5, 0.08)^2 + b(z; 1.0, 0.12)^2),
    b(z; c, w) = exp(-(z - c)^2 / (2 w^2)),

where g_k is a smooth random function of unit variance at every z (25 random Gaussian bumps of
width 0.1, normalised) and e_kz is white noise. So the std profile s(z) is high (0.25) around
the via-point (mid time) and at the end and low (0.02) elsewhere, the weights' covariance has
full rank (a random function, not a few random coefficients), and the data lie off the span of
the ProMP basis by about NOISE_STD, so the observation noise Sigma_y is a real quantity. The
correlation length of g (~0.15) is far below the 0.5 between via-point and end, so the end point
carries no information about the reward. Reward R_k = -|y_k(t_via) - VIA| with t_via the
via-point's record and VIA = 1.2 (0.2 above the mean: the best trajectories are bumped up).

As a task: T = 100, control_dt = 0.01 s (nominal), D = 1, F = 20. Initial ProMP: the
maximum-likelihood ProMP of 512 trajectories of `sample_dataset(PRNGKey(0), 512)`, so sampling
it resembles the data set. Reward: -|y_50 - 1.2| at record 50 only (no effort term, so the
episode reward equals the data set's R). Success: |y_50 - 1.2| <= 0.01.
"""
from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
from jax import Array

from mjx_mips.promp import ProMP, fit
from mjx_mips.task import record_at
from .base import Target, Task

VIA = 1.2
VIA_PHASE = 0.5
BUMP_STD = 0.25  # std at the via-point and at the end
BASE_STD = 0.02  # std elsewhere
NOISE_STD = 0.005  # white noise off the smooth part (the observation noise)
VIA_WIDTH, END_WIDTH = 0.08, 0.12  # widths of the high-variance regions, in phase units
N_BUMPS, BUMP_WIDTH = 25, 0.1  # the random smooth function g


def _bump(z: Array, centre: float | Array, width: float) -> Array:
    return jnp.exp(-0.5 * ((z - centre) / width) ** 2)


def std_profile(z: Array) -> Array:
    """s(z), the std of the smooth part of the data at phase z. [T] -> [T]."""
    return jnp.sqrt(BASE_STD**2 + BUMP_STD**2 * (_bump(z, VIA_PHASE, VIA_WIDTH) ** 2 + _bump(z, 1.0, END_WIDTH) ** 2))


def sample_dataset(key: Array, K: int, horizon: int = 100) -> tuple[Array, Array]:
    """K random trajectories and their rewards. -> (Y [K, T, 1], R [K]), T = horizon."""
    z = jnp.linspace(0.0, 1.0, horizon)
    centres = jnp.linspace(-0.1, 1.1, N_BUMPS)  # past the ends, so g is stationary on [0, 1]
    B = _bump(z[:, None], centres[None, :], BUMP_WIDTH)
    B = B / jnp.linalg.norm(B, axis=1, keepdims=True)  # unit variance of g at every z
    k_g, k_e = jax.random.split(key)
    g = jax.random.normal(k_g, (K, N_BUMPS)) @ B.T
    y = jnp.sin(jnp.pi * z) + std_profile(z) * g + NOISE_STD * jax.random.normal(k_e, (K, horizon))
    t_via = record_at(VIA_PHASE, horizon)
    R = -jnp.abs(y[:, t_via] - VIA)
    return y[..., None], R


@dataclasses.dataclass(frozen=True)
class SyntheticTask(Task):
    """A physics-free task whose initial ProMP is fitted to `sample_dataset`."""

    def init_promp(self) -> ProMP:
        Y, _ = sample_dataset(jax.random.PRNGKey(0), 512, self.horizon)
        phi, dphi = self.basis()
        return fit(Y, phi, dphi)


TASK = SyntheticTask(
    name="synthetic",
    description="paper Fig. 1: 1-D trajectories, reward = -|y(t_via) - via|, no physics",
    horizon=100,
    control_dt=0.01,
    substeps=1,
    n_basis=20,
    joints=("y",),
    rest=(0.0,),
    init_std=BUMP_STD,
    targets=(Target("via", VIA_PHASE, (VIA, 0.0, 0.0), weight=1.0, tol=0.01),),
    xml=None,
)
