"""Every setting is checked where it is defined, once, before anything compiles: one line naming
the value and what is allowed."""
import dataclasses

import pytest

from mjx_mips.experiment.config import Experiment, RunSettings, default_config, experiment_from_config
from mjx_mips.methods import get_method, method_names
from mjx_mips.mi import MISettings, auto_n_bins
from mjx_mips.validation import ConfigError



def _exp(method="mi_em", mi=None, params=None, **run) -> Experiment:
    raw = default_config() | {"batch": 64} | run
    raw["mi"] = raw["mi"] | (mi or {})
    raw["method"] = params or {}
    return experiment_from_config(raw, method)


def test_defaults_validate():
    exp = _exp()
    assert exp.run.task == "viapoint" and exp.method == "mi_em" and exp.label == "mi_em"
    assert exp.mi.bins(exp.run.batch) == auto_n_bins(64) == 4
    assert exp.params == get_method("mi_em").Params()


@pytest.mark.parametrize(
    "kw, needle",
    [
        ({"task": "nope"}, "task='nope': choose one of hole, hole_insert, multi_viapoint, panda_push, panda_reach, panda_switch100, reach7, synthetic, viapoint"),
        ({"batch": 0}, "batch=0: must be an integer >= 2"),
        ({"batch": -5}, "batch=-5: must be an integer >= 2"),
        ({"batch": "many"}, "batch='many': must be an integer"),
        ({"batch": 3}, "batch=3: must be >= 4 for the MI's equal-frequency bins"),
        ({"iterations": 0}, "iterations=0: must be an integer >= 1"),
        ({"params": {"epsilon": 0.0}}, "method.epsilon=0.0: must be > 0"),
        ({"params": {"epsilon": -1}}, "method.epsilon=-1: must be > 0"),
        ({"params": {"epsilon": float("nan")}}, "method.epsilon=nan: must be a finite number"),
        ({"params": {"estep": "both"}}, "method.estep='both': choose one of trajectory, weighted"),
        ({"method": "reward_em", "params": {"weights": "x"}}, "method.weights='x': choose one of reps, reward"),
        ({"method": "pi2", "params": {"epsilon": 1.0}}, "method.epsilon=1.0: unknown key for method pi2: its keys are min_std, h"),
        ({"method": "ppo"}, "method='ppo': choose one of mi_em, reward_em, pi2, cmaes"),
        ({"mi": {"n_bins": 1}}, "mi.n_bins=1: must be an integer >= 2"),
        ({"mi": {"n_bins": 33}}, "mi.n_bins=33: must be between 2 and batch/2 = 32"),
        ({"mi": {"miller_madow": "yes"}}, "mi.miller_madow='yes': must be true or false"),
        ({"fit_to": "x"}, "fit_to='x': choose one of desired, executed"),
        ({"seed": -1}, "seed=-1: must be an integer >= 0"),
        ({"seed": True}, "seed=True: must be an integer >= 0"),
        ({"seed": 2**32}, "seed=4294967296: must be an integer >= 0 and < 4294967296"),
        ({"seed": 2**32 - 2, "n_seeds": 3}, "n_seeds=3: seed + n_seeds must stay below 4294967296"),
        ({"overwrite": "yes"}, "overwrite='yes': must be true or false"),
        ({"out": ""}, "out='': must be a non-empty path"),
        ({"label": "a/b"}, "label='a/b': must be a plain folder name"),
        ({"colour": 3}, "colour=3: unknown key: allowed keys are task, seed"),
    ],
)
def test_bad_values_name_value_and_allowed(kw, needle):
    with pytest.raises(ConfigError) as e:
        _exp(**kw)
    assert needle in str(e.value)
    assert "\n" not in str(e.value)


def test_settings_are_checked_however_they_are_built():
    with pytest.raises(ConfigError, match="epsilon=0: must be > 0"):
        get_method("mi_em").Params(epsilon=0)
    with pytest.raises(ConfigError, match="n_bins=1: must be an integer >= 2"):
        MISettings(n_bins=1)
    with pytest.raises(ConfigError, match="iterations=0"):
        RunSettings(iterations=0)
    assert get_method("pi2").Params(h=3).h == 3.0  # normalised to float


def test_variant_labels_keep_variants_apart():
    assert _exp().label == "mi_em"
    assert _exp(params={"estep": "weighted"}).label == "mi_em-weighted"
    assert _exp("reward_em", params={"weights": "reward"}).label == "reward_em-reward"
    assert _exp("reward_em", params={"weights": "reward", "estep": "weighted"}).label == "reward_em-weighted-reward"
    assert _exp("pi2", params={"h": 3.0}).label == "pi2"  # a number is a setting, not a variant
    assert _exp(label="mine").label == "mine"


def test_every_method_setting_has_help_and_a_default():
    for name in method_names():
        for f in dataclasses.fields(get_method(name).Params):
            assert f.metadata["help"] and f.default is not dataclasses.MISSING, (name, f.name)


def test_identity_ignores_what_does_not_change_results():
    a, b = _exp(), _exp(progress=False, chunk=8, out="elsewhere", n_seeds=4)
    assert a.identity() == b.identity()
    assert a.identity() != _exp(params={"epsilon": 0.6}).identity()
    assert a.for_seed(3).run.seed == 3 and a.for_seed(3).run.n_seeds == 1
