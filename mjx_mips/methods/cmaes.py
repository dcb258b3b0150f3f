"""cmaes: CMA-ES (evosax's implementation) over the ProMP weights.

CMA-ES works in scaled coordinates x = (w - mu0) / s0, with mu0 and s0 the initial ProMP's mean
and per-weight std: its initial search distribution is then N(0, I), CMA-ES's own starting
point, and `min_std` is directly a floor on its step size. The ProMP of the state is CMA-ES's
distribution mapped back (mu_w = mu0 + s0 m, Sigma_w = sigma^2 s0 C s0). The coordinates, the
fitness and the mapping are evosax_es.py's, which runs the other evosax strategies the same way.
"""
from __future__ import annotations

import dataclasses
import functools
from typing import ClassVar

import jax
import jax.numpy as jnp
from jax import Array

from mjx_mips.methods.base import Batch, Method, Params, SearchState, floor_variance
from mjx_mips.methods.evosax_es import ScaledState, fitness_to_minimise, from_scaled, scaled_promp, scaled_start, to_scaled
from mjx_mips.promp import ProMP
from mjx_mips.validation import number, setting


@dataclasses.dataclass(frozen=True)
class CMAESParams(Params):
    std_init: float = setting(1.0, "initial step size, in units of the initial ProMP's std of each weight", number(positive=True))


CMAState = ScaledState  # evosax's CMA-ES state in scaled coordinates x = (w - mu0) / s0, mu0 [M], s0 [M]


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
        return scaled_promp(promp, inner, st.mean, (st.std**2) * st.C)

    def init(self, promp: ProMP) -> SearchState:
        es, params = self._es
        mu0, s0 = scaled_start(promp)
        es_state = es.init(jax.random.PRNGKey(0), jnp.zeros(self.n_weights), params)
        return SearchState(promp, floor_variance(promp, self.params.min_std), CMAState(es_state, mu0, s0))

    def ask(self, key: Array, state: SearchState) -> tuple[Array, SearchState]:
        es, params = self._es
        inner = state.inner
        x, es_state = es.ask(key, inner.es_state, params)
        inner = inner._replace(es_state=es_state)
        return from_scaled(x, inner), state._replace(inner=inner)

    def tell(self, state: SearchState, batch: Batch) -> tuple[SearchState, dict]:
        es, params = self._es
        inner = state.inner
        fitness = fitness_to_minimise(batch.returns, batch.valid)  # evosax minimises
        es_state, _ = es.tell(jax.random.PRNGKey(0), to_scaled(batch.W, inner), fitness, inner.es_state, params)
        inner = inner._replace(es_state=es_state)
        return state._replace(promp=self._to_promp(state.promp, inner), inner=inner), {"cma_step": es_state.std}
