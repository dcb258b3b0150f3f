"""cmaes: CMA-ES (evosax's implementation) over the ProMP weights.

CMA-ES works in scaled coordinates x = (w - mu0) / s0, with mu0 and s0 the initial ProMP's mean
and per-weight std: its initial search distribution is then N(0, I), CMA-ES's own starting
point, and `min_std` is directly a floor on its step size. The ProMP of the state is CMA-ES's
distribution mapped back (mu_w = mu0 + s0 m, Sigma_w = sigma^2 s0 C s0).
"""
from __future__ import annotations

import dataclasses
import functools
from typing import Any, ClassVar, NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from mjx_mips.linalg import make_spd
from mjx_mips.methods.base import Batch, Method, Params, SearchState, floor_variance
from mjx_mips.promp import ProMP
from mjx_mips.validation import number, setting


@dataclasses.dataclass(frozen=True)
class CMAESParams(Params):
    std_init: float = setting(1.0, "initial step size, in units of the initial ProMP's std of each weight", number(positive=True))


class CMAState(NamedTuple):
    """evosax's CMA-ES state in scaled coordinates x = (w - mu0) / s0, and the scale s0 [M]."""

    es_state: Any
    mu0: Array
    s0: Array


@dataclasses.dataclass(frozen=True)
class CMAES(Method):
    name: ClassVar[str] = "cmaes"
    Params: ClassVar[type] = CMAESParams

    @functools.cached_property
    def _es(self):
        """evosax's CMA_ES and its params, computed once and eagerly (also when first asked for
        inside a trace), so that every compilation sees the same constants."""
        from evosax.algorithms import CMA_ES  # imported here: only this method needs evosax

        with jax.ensure_compile_time_eval():
            es = CMA_ES(population_size=self.batch, solution=jnp.zeros(self.n_weights))
            return es, es.default_params.replace(std_init=self.params.std_init, std_min=self.params.min_std)

    def _to_promp(self, promp: ProMP, inner: CMAState) -> ProMP:
        st = inner.es_state
        mu_w = inner.mu0 + inner.s0 * st.mean
        Sigma_w = (st.std**2) * st.C * jnp.outer(inner.s0, inner.s0)
        return promp._replace(mu_w=mu_w, Sigma_w=make_spd(Sigma_w))

    def init(self, promp: ProMP) -> SearchState:
        es, params = self._es
        s0 = jnp.sqrt(jnp.diag(promp.Sigma_w))
        es_state = es.init(jax.random.PRNGKey(0), jnp.zeros(self.n_weights), params)
        return SearchState(promp, floor_variance(promp, self.params.min_std), CMAState(es_state, promp.mu_w, s0))

    def ask(self, key: Array, state: SearchState) -> tuple[Array, SearchState]:
        es, params = self._es
        inner = state.inner
        x, es_state = es.ask(key, inner.es_state, params)
        inner = inner._replace(es_state=es_state)
        return inner.mu0 + inner.s0 * x, state._replace(inner=inner)

    def tell(self, state: SearchState, batch: Batch) -> tuple[SearchState, dict]:
        es, params = self._es
        inner = state.inner
        R, valid = batch.returns, batch.valid
        # evosax minimises; invalid rollouts rank below every valid one.
        fitness = jnp.where(valid, -R, jnp.max(jnp.where(valid, -R, -jnp.inf)) + 1.0)
        x = (batch.W - inner.mu0) / inner.s0
        es_state, _ = es.tell(jax.random.PRNGKey(0), x, fitness, inner.es_state, params)
        inner = inner._replace(es_state=es_state)
        return state._replace(promp=self._to_promp(state.promp, inner), inner=inner), {"cma_step": es_state.std}
