"""Settings: one typed definition per setting, checked once, where it is defined.

A group of settings is a frozen dataclass deriving from `Settings`; each field is declared with
`setting(default, help, check)`: its type, default, one-line documentation and its check live on
one line. `Settings.__post_init__` runs every field's check, so an instance that exists is valid,
whether it was built in Python or by Hydra from the command line (`OmegaConf.to_object`).
A failed check raises `ConfigError`, whose message is one line naming the value and what is
allowed ("epsilon=0: must be > 0").

Field metadata:
    help     one line, shown in the docs
    check    value -> value (normalised), raising ConfigError
    variant  True for a choice that makes a method a different variant: its non-default value
             goes into the run folder's name (`Settings.variant_suffix`)
"""
from __future__ import annotations

import dataclasses
import math
import numbers
import operator
from typing import Any, Callable, Iterable

import numpy as np


class ConfigError(ValueError):
    """A setting that is not allowed; the message is one line naming it and what is allowed."""

    def __init__(self, key: str, value: Any, allowed: str):
        self.key, self.value, self.allowed = key, value, allowed
        super().__init__(f"{key}={value!r}: {allowed}")

    def under(self, prefix: str) -> "ConfigError":
        """The same error for the setting seen at `prefix`.key (e.g. "method.")."""
        return ConfigError(prefix + self.key, self.value, self.allowed)


def setting(default: Any = dataclasses.MISSING, help: str = "", check: Callable | None = None, variant: bool = False):
    """A dataclass field of a Settings class (see the module docstring)."""
    return dataclasses.field(default=default, metadata={"help": help, "check": check, "variant": variant})


class Settings:
    """Mixin of frozen settings dataclasses: checks every field on construction."""

    def __post_init__(self):
        for f in dataclasses.fields(self):
            check = f.metadata.get("check")
            if check is not None:
                object.__setattr__(self, f.name, check(f.name, getattr(self, f.name)))

    def variant_suffix(self) -> str:
        """"-value" for each variant field that differs from its default, in field order."""
        parts = []
        for f in dataclasses.fields(self):
            if f.metadata.get("variant") and getattr(self, f.name) != f.default:
                parts.append(f"-{getattr(self, f.name)}")
        return "".join(parts)


# --------------------------------------------------------------------------- checks
# Each takes (name, value) and returns the value, normalised, or raises ConfigError.


def _is_real(value: Any) -> bool:
    """A real number, not a truth value: Python's int and float and NumPy's integer and floating
    scalars (numbers.Real: np.float32(0.5) is a setting from Python as 0.5 is), not bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _is_int(value: Any) -> bool:
    if not _is_real(value):
        return False
    try:
        operator.index(value)
    except TypeError:
        return math.isfinite(value) and float(value).is_integer()
    return True


def integer(low: int | None = None, high: int | None = None) -> Callable:
    """An integer (a float with an integral value is accepted) in [low, high]."""
    bounds = (f" >= {low}" if low is not None else "") + (f" and < {high}" if high is not None else "")

    def check(name: str, value: Any) -> int:
        if not _is_int(value):
            raise ConfigError(name, value, "must be an integer" + bounds)
        v = int(value)
        if (low is not None and v < low) or (high is not None and v >= high):
            raise ConfigError(name, value, "must be an integer" + bounds)
        return v

    return check


def optional(check: Callable) -> Callable:
    """None, or a value that passes `check`."""
    return lambda name, value: None if value is None else check(name, value)


# The device computes in float32: a setting outside its range would be inf there, and a positive
# one below its smallest normal number 0 (XLA's CPU flushes subnormals to zero).
FLOAT32_MAX = 3.4028234663852886e38
FLOAT32_TINY = 1.1754943508222875e-38


def number(positive: bool = False, non_negative: bool = False) -> Callable:
    """A finite number of float32's range (> 0 or >= 0 if asked), 0 or at least float32's
    smallest normal number in size: a smaller one is 0 on the device, where it would mean what 0
    means (a rate of 1e-39 is none)."""

    def check(name: str, value: Any) -> float:
        if not _is_real(value) or not math.isfinite(value):
            raise ConfigError(name, value, "must be a finite number")
        if abs(value) > FLOAT32_MAX:
            raise ConfigError(name, value, f"must be a number of float32's range (|value| <= {FLOAT32_MAX:.7g})")
        if positive and not value > 0:
            raise ConfigError(name, value, "must be > 0")
        if non_negative and value < 0:
            raise ConfigError(name, value, "must be >= 0")
        if value != 0 and abs(value) < FLOAT32_TINY:
            size = f">= {FLOAT32_TINY:.7g}" if value > 0 and (positive or non_negative) else f"0 or at least {FLOAT32_TINY:.7g} in size"
            raise ConfigError(name, value, f"must be {size} (float32's smallest normal number; less is 0 on the device)")
        return float(value)

    return check


def fraction(name: str, value: Any) -> float:
    """A number in [0, 1] (`number`: 0 or at least float32's smallest normal number)."""
    value = number()(name, value)
    if not 0.0 <= value <= 1.0:
        raise ConfigError(name, value, "must be a number in [0, 1]")
    return value


def open_fraction(name: str, value: Any) -> float:
    """A number in (0, 1), at least float32's smallest normal number (`number`), such as a
    probability or a rate that must be neither none nor certain."""
    value = number(positive=True)(name, value) if _is_real(value) and value > 0 else number()(name, value)
    if not 0.0 < value < 1.0:
        raise ConfigError(name, value, "must be a number in (0, 1)")
    return value


def choice(allowed: Iterable[str]) -> Callable:
    """One of the allowed strings."""
    allowed = tuple(allowed)

    def check(name: str, value: Any) -> str:
        if value not in allowed:
            raise ConfigError(name, value, f"choose one of {', '.join(allowed)}")
        return value

    return check


def boolean(name: str, value: Any) -> bool:
    """true or false (a NumPy bool too)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ConfigError(name, value, "must be true or false")
    return bool(value)


def integer_or_auto(low: int | None = None, high: int | None = None) -> Callable:
    """"auto" (resolved later) or an integer in [low, high)."""
    as_int = integer(low, high)

    def check(name: str, value: Any):
        return value if value == "auto" else as_int(name, value)

    return check
