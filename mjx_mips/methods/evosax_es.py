"""evosax: an evosax strategy (`method.strategy`) over the ProMP weights, with a population of K.

Every strategy works, as `cmaes` does, in scaled coordinates x = (w - mu0) / s0, with mu0 and s0
the initial ProMP's mean and per-weight std, so that `std_init` = 1 makes its first population
N(0, I) in x: the initial ProMP, where every other method starts too. Fitness is -returns
(evosax minimises), invalid rollouts ranked below every valid one. The ProMP of the state is the
distribution the strategy samples its next population from, mapped back
(mu_w = mu0 + s0 m, Sigma_w = s0 C_x s0, C_x the covariance in x):

| strategy | evosax | C_x | `std_init` (prior stds) | `lr` ("auto") | population |
|---|---|---|---|---|---|
| cma_es | CMA_ES | sigma^2 C, full | initial step size sigma | (none) | K >= 2 |
| sep_cma_es | Sep_CMA_ES | sigma^2 diag(c) | initial step size sigma | c_mean, the mean's learning rate (1.0) | K >= 2 |
| open_es | Open_ES, antithetic, Adam | sigma^2 I, sigma fixed | the perturbation std sigma (constant) | Adam's learning rate (0.3) | K even |
| pgpe | PGPE, ClipUp | diag(sigma^2), sigma adapted | initial std of every weight | ClipUp's learning rate, max speed 2 lr (0.1) | K even |
| snes | SNES | diag(sigma^2), sigma adapted | initial std of every weight | the mean's learning rate (1.0) | K >= 2 |
| xnes | xNES | sigma^2 B^T B | initial step size sigma (B = I) | the mean's learning rate (1.0) | K >= 2 |
| simple_ga | SimpleGA, no crossover | elites' scatter + sigma^2 I | std of the first generation | (none) | elite_ratio * K >= 1 |

The "auto" learning rates are evosax's defaults (Sep-CMA-ES's c_mean, the NES's step) or, for
open_es (SGD at 1e-3 in evosax, Adam here) and pgpe (ClipUp at 0.01 in evosax), the best of
0.03, 0.1, 0.3 (open_es also 1, 3) on viapoint at K = 256, 2 seeds, 30 iterations; so is
simple_ga's mutation_std (of 0.03, 0.1, 0.3; results/README.md).

**simple_ga** has no Gaussian: its first generation is N(0, std_init^2 I), as for the others,
and each later one a uniformly drawn elite of the last plus N(0, sigma^2 I), sigma =
`mutation_std` ("auto": 0.1 prior stds). mu_w and Sigma_w are the mean and covariance of the
generation it samples next: the elites' mean and their scatter (1 / n_elites) plus sigma^2 I
(mapped back), so the mean trajectory the runner evaluates is the elites' mean, and trace /
log-det of Sigma_w measure how far the elites spread. `elite_ratio` ("auto": evosax's 0.5) is its
fraction of parents. Only simple_ga takes these two, and every strategy but simple_ga takes `lr`.

**xnes**: evosax 0.3.2 initialises both xNES's step size and its matrix B with std_init (the
first population would have std std_init^2); B starts here at I instead, so std_init means what
it means for the others. Its B is updated entrywise (B * exp(...), not a matrix exponential), so
B stays diagonal: evosax's xNES adapts a global step size and one factor per weight.

`min_std` floors the adapted step size sigma (cma_es, sep_cma_es: evosax's std_min; pgpe, snes:
each weight's sigma; xnes: the global sigma), in prior stds. Population constraints that K does
not meet are refused when the method is built, before anything compiles.

Each strategy is one row of `_STRATEGIES` (`Strategy`: how it is built from the settings, the
moments of its next population, its learning-rate default, its population rule); the method
itself has no per-strategy branch. **cmaes** (methods/cmaes.py) is the cma_es row under its own
name and settings (std_init alone, its runs' folder "cmaes"); it keeps the initial ProMP as given
until its first update and reports its step size as `cma_step`, so its results are those it
had as a module of its own, bitwise.
"""
from __future__ import annotations

import dataclasses
import functools
from typing import Any, Callable, ClassVar, NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from mjx_mips.linalg import make_spd
from mjx_mips.methods.base import Batch, Method, Params, SearchState, floor_variance
from mjx_mips.promp import ProMP
from mjx_mips.validation import ConfigError, choice, number, setting

_GA_DEFAULT = {"elite_ratio": 0.5, "mutation_std": 0.1}  # simple_ga's own settings


# --------------------------------------------------------------------------- shared with cmaes.py
class ScaledState(NamedTuple):
    """An evosax state in scaled coordinates x = (w - mu0) / s0, and mu0 [M], s0 [M]."""

    es_state: Any
    mu0: Array
    s0: Array


def scaled_start(promp: ProMP) -> tuple[Array, Array]:
    """(mu0, s0): the origin and per-weight unit of the scaled coordinates, from the initial ProMP."""
    return promp.mu_w, jnp.sqrt(jnp.diag(promp.Sigma_w))


def to_scaled(W: Array, inner: ScaledState) -> Array:
    """x = (w - mu0) / s0. W [..., M] -> [..., M]."""
    return (W - inner.mu0) / inner.s0


def from_scaled(x: Array, inner: ScaledState) -> Array:
    """w = mu0 + s0 x. x [..., M] -> [..., M]."""
    return inner.mu0 + inner.s0 * x


def fitness_to_minimise(returns: Array, valid: Array) -> Array:
    """evosax's fitness [K]: -returns, invalid rollouts ranked below every valid one."""
    return jnp.where(valid, -returns, jnp.max(jnp.where(valid, -returns, -jnp.inf)) + 1.0)


def scaled_promp(promp: ProMP, inner: ScaledState, mean: Array, cov: Array) -> ProMP:
    """The ProMP of a distribution N(mean [M], cov [M, M]) in scaled coordinates."""
    return promp._replace(mu_w=from_scaled(mean, inner), Sigma_w=make_spd(cov * jnp.outer(inner.s0, inner.s0)))


# --------------------------------------------------------------------------- the strategies
class Strategy(NamedTuple):
    """One evosax strategy's adapter. build(p, K, x0) -> (evosax strategy, its params) for the
    settings p (an EvosaxParams), population K and x0 = zeros [M], run eagerly once per method;
    moments(method, es_state) -> mean [M], covariance [M, M] in x of its next population; lr: the
    "auto" learning rate (None: it takes none); floors: min_std floors its adapted std here (the
    CMA-ES read evosax's std_min; open_es and simple_ga keep theirs constant); even: antithetic
    pairs need an even population."""

    build: Callable
    moments: Callable
    lr: float | None = None
    floors: bool = False
    even: bool = False


def _cma_es(p, K, x0):
    from evosax import algorithms as A

    es = A.CMA_ES(population_size=K, solution=x0)
    return es, es.default_params.replace(std_init=p.std_init, std_min=p.min_std)


def _sep_cma_es(p, K, x0):
    from evosax import algorithms as A

    es = A.Sep_CMA_ES(population_size=K, solution=x0)
    return es, es.default_params.replace(std_init=p.std_init, std_min=p.min_std, c_mean=p.learning_rate)


def _open_es(p, K, x0):
    import optax
    from evosax import algorithms as A

    es = A.Open_ES(population_size=K, solution=x0, use_antithetic_sampling=True,
                   optimizer=optax.adam(p.learning_rate), std_schedule=optax.constant_schedule(p.std_init))
    return es, es.default_params


def _pgpe(p, K, x0):
    from evosax import algorithms as A
    from evosax.core.optimizer import clipup

    es = A.PGPE(population_size=K, solution=x0, optimizer=clipup(learning_rate=p.learning_rate, max_velocity=2 * p.learning_rate))
    return es, es.default_params.replace(std_init=p.std_init)


def _nes(name):
    def build(p, K, x0):
        import optax
        from evosax import algorithms as A

        es = getattr(A, name)(population_size=K, solution=x0, optimizer=optax.sgd(p.learning_rate))
        return es, es.default_params.replace(std_init=jnp.asarray(p.std_init))
    return build


def _simple_ga(p, K, x0):
    import optax
    from evosax import algorithms as A

    es = A.SimpleGA(population_size=K, solution=x0, std_schedule=optax.constant_schedule(p.ga("mutation_std")))
    es.elite_ratio = p.ga("elite_ratio")
    return es, es.default_params


def _elites_moments(method, es_state):
    """simple_ga: the elites' mean and scatter plus the mutation's sigma^2 I (the first generation: N(0, std_init^2 I))."""
    es, _ = method._es
    M = method.n_weights
    elite = es_state.population[jnp.argsort(es_state.fitness)[: es.num_elites]]
    d = elite - jnp.mean(elite, axis=0)
    cov = d.T @ d / es.num_elites + es_state.std**2 * jnp.eye(M)
    first = es_state.generation_counter == 0  # before the first tell
    return jnp.mean(elite, axis=0), jnp.where(first, method.params.std_init**2 * jnp.eye(M), cov)


_STRATEGIES = {
    "cma_es": Strategy(_cma_es, lambda m, st: (st.mean, (st.std**2) * st.C)),
    "sep_cma_es": Strategy(_sep_cma_es, lambda m, st: (st.mean, jnp.diag(st.std**2 * st.C)), lr=1.0),
    "open_es": Strategy(_open_es, lambda m, st: (st.mean, st.std**2 * jnp.eye(m.n_weights)), lr=0.3, even=True),  # lr: results/README.md
    "pgpe": Strategy(_pgpe, lambda m, st: (st.mean, jnp.diag(st.std**2)), lr=0.1, floors=True, even=True),  # lr: results/README.md
    "snes": Strategy(_nes("SNES"), lambda m, st: (st.mean, jnp.diag(st.std**2)), lr=1.0, floors=True),
    "xnes": Strategy(_nes("xNES"), lambda m, st: (st.mean, st.std**2 * (st.B.T @ st.B)), lr=1.0, floors=True),
    "simple_ga": Strategy(_simple_ga, _elites_moments),
}
STRATEGIES = tuple(_STRATEGIES)  # method=evosax's choices (method=cmaes is cma_es under its own name)


# --------------------------------------------------------------------------- settings
def _auto_or(check: Callable) -> Callable:
    return lambda name, value: value if value == "auto" else check(name, value)


def _ratio(name: str, value: Any) -> float:
    v = number(positive=True)(name, value)
    if v > 1:
        raise ConfigError(name, value, "must be in (0, 1]")
    return v


@dataclasses.dataclass(frozen=True)
class EvosaxParams(Params):
    strategy: str = setting("sep_cma_es", "the evosax strategy: " + ", ".join(STRATEGIES), choice(STRATEGIES), variant=True)
    std_init: float = setting(1.0, "std of the first population (open_es: constant), in the initial ProMP's std of each weight", number(positive=True))
    lr: Any = setting("auto", "the mean's learning rate (sep_cma_es: c_mean; open_es: Adam's; pgpe: ClipUp's; snes, xnes: NES's); auto: the strategy's default", _auto_or(number(positive=True)))
    elite_ratio: Any = setting("auto", "simple_ga: fraction of the population kept as parents; auto: 0.5", _auto_or(_ratio))
    mutation_std: Any = setting("auto", "simple_ga: the mutation's std, in prior stds; auto: 0.1", _auto_or(number(positive=True)))

    def __post_init__(self):
        super().__post_init__()
        if self.lr != "auto" and _STRATEGIES[self.strategy].lr is None:
            raise ConfigError("lr", self.lr, f"strategy {self.strategy} has no learning rate; leave it auto")
        for key in _GA_DEFAULT:
            if getattr(self, key) != "auto" and self.strategy != "simple_ga":
                raise ConfigError(key, getattr(self, key), f"only simple_ga takes it, not {self.strategy}; leave it auto")

    def variant_suffix(self) -> str:
        """The strategy names every run folder, the default one too ("evosax-sep_cma_es")."""
        rest = super().variant_suffix()
        default = type(self).__dataclass_fields__["strategy"].default
        return rest if self.strategy != default else f"-{self.strategy}{rest}"

    @property
    def learning_rate(self) -> float | None:
        return _STRATEGIES[self.strategy].lr if self.lr == "auto" else self.lr

    def ga(self, key: str) -> float:
        """simple_ga's elite_ratio or mutation_std, "auto" resolved."""
        return _GA_DEFAULT[key] if getattr(self, key) == "auto" else getattr(self, key)


# --------------------------------------------------------------------------- the method
@dataclasses.dataclass(frozen=True)
class EvosaxES(Method):
    name: ClassVar[str] = "evosax"
    Params: ClassVar[type] = EvosaxParams
    # As its own module had it, cmaes starts from the initial ProMP as given (not its moments
    # mapped back, which drop Sigma_w's off-diagonal terms) and reports its step size (`_info`).
    keeps_initial_promp: ClassVar[bool] = False

    @property
    def strategy(self) -> Strategy:
        return _STRATEGIES[self.params.strategy]

    def __post_init__(self):
        super().__post_init__()
        p, K = self.params, self.batch
        if self.strategy.even and K % 2:
            raise ConfigError("batch", K, f"strategy {p.strategy} samples antithetic pairs: the population must be even")
        if p.strategy == "simple_ga" and int(p.ga("elite_ratio") * K) < 1:
            raise ConfigError("method.elite_ratio", p.elite_ratio, f"leaves 0 elites of batch={K}: elite_ratio * batch must be >= 1")

    @functools.cached_property
    def _es(self):
        """The evosax strategy and its params, computed once and eagerly (also when first asked
        for inside a trace), so that every compilation sees the same constants."""
        with jax.ensure_compile_time_eval():  # evosax imported in the builders: only these methods need it
            return self.strategy.build(self.params, self.batch, jnp.zeros(self.n_weights))

    def moments(self, es_state) -> tuple[Array, Array]:
        """The mean [M] and covariance [M, M], in x, of the strategy's next population."""
        return self.strategy.moments(self, es_state)

    def _floored(self, es_state):
        if self.strategy.floors:
            return es_state.replace(std=jnp.maximum(es_state.std, self.params.min_std))
        return es_state

    def init(self, promp: ProMP) -> SearchState:
        es, params = self._es
        mu0, s0 = scaled_start(promp)
        key, M, K = jax.random.PRNGKey(0), self.n_weights, self.batch
        if self.params.strategy == "simple_ga":
            es_state = es.init(key, jnp.zeros((K, M)), jnp.full((K,), jnp.inf), params)
        else:
            es_state = es.init(key, jnp.zeros(M), params)
        if self.params.strategy == "xnes":
            es_state = es_state.replace(B=jnp.eye(M))
        inner = ScaledState(es_state, mu0, s0)
        start = promp if self.keeps_initial_promp else scaled_promp(promp, inner, *self.moments(es_state))
        return SearchState(start, floor_variance(promp, self.params.min_std), inner)

    def ask(self, key: Array, state: SearchState) -> tuple[Array, SearchState]:
        es, params = self._es
        x, es_state = es.ask(key, state.inner.es_state, params)
        if self.params.strategy == "simple_ga":  # no parents yet: the first generation as for the others
            first = self.params.std_init * jax.random.normal(key, x.shape, x.dtype)
            x = jnp.where(es_state.generation_counter == 0, first, x)
        inner = state.inner._replace(es_state=es_state)
        return from_scaled(x, inner), state._replace(inner=inner)

    def tell(self, state: SearchState, batch: Batch) -> tuple[SearchState, dict]:
        es, params = self._es
        inner = state.inner
        fitness = fitness_to_minimise(batch.returns, batch.valid)
        es_state, _ = es.tell(jax.random.PRNGKey(0), to_scaled(batch.W, inner), fitness, inner.es_state, params)
        inner = inner._replace(es_state=self._floored(es_state))
        mean, cov = self.moments(inner.es_state)
        return state._replace(promp=scaled_promp(state.promp, inner, mean, cov), inner=inner), self._info(inner.es_state, cov)

    def _info(self, es_state, cov) -> dict:
        return {"es_std": jnp.sqrt(jnp.mean(jnp.diag(cov)))}  # RMS std of the next population, in prior stds
