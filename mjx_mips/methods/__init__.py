"""Policy-search methods, one module each, registered by name.

    from mjx_mips.methods import get_method, method_names
    Method = get_method("mi_em")                          # the class; Method.Params its settings
    method = Method(Method.Params(epsilon=0.3), batch=256, n_weights=50)
    method = make_method("mi_em", 256, 50, epsilon=0.3)   # the same

| name | module | update |
|---|---|---|
| mi_em | mi_em.py | the paper: REPS d_k, MI eta_t, delta_kt = eta_t d_k, weighted EM |
| reward_em | reward_em.py | the reference [6]: the same EM with delta_kt = d_k |
| pi2 | pi2.py | PI2, per-timestep cost-to-go probabilities |
| cmaes | cmaes.py | CMA-ES (evosax) over the weights: evosax_es.py's cma_es strategy under its own name |
| mi_em_tempered | mi_em_tempered.py | per-timestep tempered REPS weights d_k^(e_t) in the weighted E-step |
| mi_em_blend | mi_em_blend.py | each timestep's marginal moved towards the reference's fit by e_t |
| mi_em_cond | mi_em_cond.py | the reference's fit at the relevant timesteps (remembered MI: running max, or a test against the null), the current distribution's conditional given them elsewhere (Jeffrey's rule) |
| mi_em_mix | mi_em_mix.py | each weight moved towards the reference's fit by its basis function's relevance (remembered MI), no projection |
| evosax | evosax_es.py | an evosax strategy (`strategy`: cma_es, sep_cma_es, open_es, pgpe, snes, xnes, simple_ga; one table row each) over the weights |

Adding a method: a module defining a `Method` subclass (name, Params, tell), and one line below.
"""
from __future__ import annotations

from mjx_mips.methods._em import EMMethod, EMParams
from mjx_mips.methods._relevance import MEMORIES, RememberingEM, relevance, relevance_of_memory, remembered_relevance
from mjx_mips.methods.base import Batch, Method, Params, SearchState, apply_floor
from mjx_mips.methods.cmaes import CMAES
from mjx_mips.methods.evosax_es import EvosaxES
from mjx_mips.methods.mi_em import MIEM
from mjx_mips.methods.mi_em_blend import MIEMBlend
from mjx_mips.methods.mi_em_cond import MIEMCond
from mjx_mips.methods.mi_em_mix import MIEMMix
from mjx_mips.methods.mi_em_tempered import MIEMTempered
from mjx_mips.methods.pi2 import PI2
from mjx_mips.methods.reward_em import RewardEM
from mjx_mips.validation import ConfigError

# EMMethod / EMParams: the EM methods' base (a new EM method defines delta); RememberingEM: the
# running-maximum relevance the mi_em_cond family keeps; relevance: e_t [T] of a batch under an
# MI variant's Params (the studies read it as the methods do)
__all__ = ["Batch", "EMMethod", "EMParams", "MEMORIES", "Method", "Params", "RememberingEM", "SearchState", "apply_floor", "get_method",
           "make_method", "method_names", "register", "relevance", "relevance_of_memory",
           "remembered_relevance"]

_REGISTRY: dict[str, type[Method]] = {}


def register(cls: type[Method]) -> type[Method]:
    """Add a Method subclass under cls.name (new names only). Returns cls."""
    if not (isinstance(cls, type) and issubclass(cls, Method)):
        raise TypeError(f"register() takes a Method subclass, got {cls!r}")
    old = _REGISTRY.get(cls.name)
    if old is not None and old is not cls:
        raise ValueError(f"a different method named {cls.name!r} is registered already")
    _REGISTRY[cls.name] = cls
    return cls


for _cls in (MIEM, RewardEM, PI2, CMAES, MIEMTempered, MIEMBlend, EvosaxES, MIEMMix, MIEMCond):  # the registry: one entry per method
    register(_cls)


def method_names() -> list[str]:
    """The registered methods, in registration order."""
    return list(_REGISTRY)


def get_method(name: str) -> type[Method]:
    """The Method class registered as `name`. Raises ConfigError naming the valid methods."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ConfigError("method", name, f"choose one of {', '.join(_REGISTRY)}") from None


def make_method(name: str, batch: int, n_weights: int, **params) -> Method:
    """The method `name` for K = batch samples of M = n_weights weights, with these settings."""
    cls = get_method(name)
    return cls(cls.Params(**params), batch, n_weights)
