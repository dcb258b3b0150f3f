"""Parameters of which the fast tier runs a few and the full tier (`--full`) all."""
import pytest


def fast_first(values, fast=1, ids=None):
    """values as pytest parameters, all but the first `fast` marked slow. ids: one per value."""
    ids = list(ids) if ids is not None else [None] * len(values)
    return [v if i < fast and ids[i] is None else pytest.param(v, id=ids[i], marks=() if i < fast else pytest.mark.slow)
            for i, v in enumerate(values)]
