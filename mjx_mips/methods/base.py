"""What every policy-search method is: params, a state pytree, and init / ask / tell (as in evosax).

    method = get_method("mi_em")(EMParams(epsilon=0.5), batch=256, n_weights=50)
    state = method.init(promp)                    # SearchState
    W, state = method.ask(key, state)             # W [K, M] sampled ProMP weights
    state, info = method.tell(state, batch)       # batch: Batch of the K rollouts; info: metrics

A method is a frozen dataclass (hashable, a closure constant under jit) holding its `Params`, the
batch size K and the number of weights M; its functions are pure. The default `init` and `ask`
sample N(mu_w, Sigma_w) around an exploration floor; a method overrides what it does differently.
Every method keeps the floor on diag(Sigma_w) (`min_std`, a fraction of each weight's initial
std), so none collapses by accident.
"""
from __future__ import annotations

import abc
import dataclasses
from typing import Any, ClassVar, NamedTuple

import jax.numpy as jnp
from jax import Array

from mjx_mips.promp import ProMP, sample_weights
from mjx_mips.validation import Settings, integer, number, setting


class SearchState(NamedTuple):
    """promp: the current search distribution; floor_var [M]: exploration floor of diag(Sigma_w);
    inner: method-specific state (evosax's for CMA-ES, () otherwise)."""

    promp: ProMP
    floor_var: Array
    inner: Any = ()


class Batch(NamedTuple):
    """The K rollouts of one iteration, as a method sees them. Invalid samples (valid False: the
    simulation blew up) hold zeros in Y, rewards and returns and must carry no weight.

    W [K, M]: the sampled weights; Y [K, T, D]: the trajectories fitted (desired or executed);
    rewards [K, T]; returns [K] = sum_t rewards; valid [K] bool;
    mi_t [T]: MI between each timestep's values Y[:, t] and the returns (eq 1's MI), measured once
    per batch by the search with the run's `MISettings`; mi_floor: what that estimator reads, in
    expectation, for values that carry no information (`MISettings.independence_level`); mi_null
    [P, T]: what it reads on this batch with the rewards paired to other samples (`mi.null_profile`),
    measured only for a method whose `needs_null` is true (None otherwise).
    """

    W: Array
    Y: Array
    rewards: Array
    returns: Array
    valid: Array
    mi_t: Array
    mi_floor: float = 0.0
    mi_null: Array | None = None


@dataclasses.dataclass(frozen=True)
class Params(Settings):
    """Settings every method has. Subclass per method, adding its own fields (each a `setting`)."""

    min_std: float = setting(0.01, "exploration floor: fraction of each weight's initial std", number(non_negative=True))


def apply_floor(Sigma_w: Array, floor_var: Array) -> Array:
    """Raise diag(Sigma_w) to at least floor_var [M] by adding a PSD diagonal. -> [M, M]."""
    return Sigma_w + jnp.diag(jnp.maximum(floor_var - jnp.diag(Sigma_w), 0.0))


def floor_variance(promp: ProMP, min_std: float) -> Array:
    """The exploration floor [M]: (min_std * initial std of each weight)^2."""
    return (min_std**2) * jnp.diag(promp.Sigma_w)


@dataclasses.dataclass(frozen=True)
class Method(abc.ABC):
    """Base of every method. Subclasses set `name`, `Params`, and define `tell` (and override
    `init` / `ask` where they differ). params: the method's Params; batch: K; n_weights: M."""

    name: ClassVar[str]
    Params: ClassVar[type[Params]]

    params: Params
    batch: int
    n_weights: int

    def __post_init__(self):
        if not isinstance(self.params, self.Params):
            raise TypeError(f"{self.name} takes {self.Params.__name__}, got {type(self.params).__name__}")
        integer(2)("batch", self.batch)

    @property
    def needs_null(self) -> bool:
        """Whether tell reads the batch's null MI profile (`Batch.mi_null`): the search measures it
        only then."""
        return bool(getattr(self.params, "needs_null", False))

    @property
    def label(self) -> str:
        """Name of a run folder of this method: the name plus its non-default variant choices."""
        return self.name + self.params.variant_suffix()

    @property
    def ask_key(self):
        """What `ask` computes from beside its inputs, for sharing its compiled program between
        searches (mjx_mips.search.shared): (the default ask, K, M) where a method keeps the default,
        which reads no setting, so methods that sample alike share one program; the method
        itself (every setting) where it asks otherwise."""
        if type(self).ask is Method.ask:
            return (Method.ask, self.batch, self.n_weights)
        return self

    def init(self, promp: ProMP) -> SearchState:
        return SearchState(promp, floor_variance(promp, self.params.min_std))

    def ask(self, key: Array, state: SearchState) -> tuple[Array, SearchState]:
        return sample_weights(state.promp, key, self.batch), state

    @abc.abstractmethod
    def tell(self, state: SearchState, batch: Batch) -> tuple[SearchState, dict]:
        """The update from one batch of rollouts. -> (new state, info: scalar metrics)."""
