"""The numerical policy: the precision of every matrix product, and a way to run any function
with its products rounded as a GPU's tensor cores round them, to test what reduced precision does.

Why a policy. JAX computes a float32 matrix product at its backend's default precision. On the
CPU that is float32. On NVIDIA GPUs since Ampere (A100, H100, H200) it is TF32: each operand is
rounded to a 10-bit mantissa (relative error up to 2**-11 = 4.9e-4, against float32's 6e-8)
and the products are summed in float32 (docs.jax.dev, "Matmul precision"). The same program then
means different numbers on the two machines: on one H200 at K = 4096, mi_em_cond's conditional
update exploded within 65 iterations where the CPU's stayed finite (docs/method.md, "Numerical
policy", says what was measured and why each part is set as it is).

    PRECISION                       part -> the precision its products are computed at (the policy)
    at_precision(part)(fn)          fn, traced with PRECISION[part] as JAX's default matmul precision
    products_at(precision, part)    a context in which `part` (or every part) is traced at `precision` instead
                                    (to measure what the policy buys: sweeps/precision.py)
    round_mantissa(x, bits)         x [...] float32 rounded to `bits` mantissa bits (nearest, ties to even)
    with_rounded_products(fn, bits) fn with both operands of every dot product rounded first:
                                    TF32 emulated on any machine (bits=10)

`at_precision` wraps each part at its one home (the physics and the trajectory maps in rollout,
mi, reps, em, the conditional in promp, the rest of a method's ask and tell in search), so a caller's own
`jax.default_matmul_precision` does not leak into them and the CPU and the GPU compute the same
float32 products. The precision is fixed when a program is traced: a product inside it that
names its own precision keeps it.
"""
from __future__ import annotations

import contextlib
import contextvars
import functools
from typing import Callable, Iterator

import jax
import jax.numpy as jnp
from jax import lax

# The policy, part by part (docs/method.md, "Numerical policy"; measured by sweeps/precision.py,
# with TF32 emulated on the CPU in results/precision-cpu-k1024.md). "highest" is full float32 on the GPU (no TF32, no bf16 passes) and what
# the CPU computes anyway, so a run means the same on both.
PRECISION = {
    "physics": "highest",       # MJX's step (mjx_mips.rollout)
    "trajectories": "highest",  # Psi^T w, the servo targets and the scores (rollout's prepare / finish)
    "mi": "highest",            # the MI profile and its null (mjx_mips.mi): one-hot histograms, exact counts
    "reps": "highest",          # the REPS weights (mjx_mips.reps)
    "em": "highest",            # the EM fit (mjx_mips.em): QR of square-root factors, the M-step's sums
    "conditional": "highest",   # mi_em_cond's Jeffrey's rule (promp.keep_conditional)
    "update": "highest",        # the rest of a method's ask and tell (sampling, mixing, metrics)
}
PARTS = tuple(PRECISION)
TF32_MANTISSA_BITS = 10
FLOAT32_MANTISSA_BITS = 23

# products_at's setting: (the part it applies to, or None for every part; the precision)
_OVERRIDE: contextvars.ContextVar[tuple[str | None, str] | None] = contextvars.ContextVar("mjx_mips_products", default=None)


def _check_part(part: str) -> None:
    if part not in PRECISION:
        raise ValueError(f"part={part!r}: choose one of {', '.join(PARTS)}")


def precision_of(part: str) -> str:
    """The precision `part`'s products are traced at now: PRECISION[part], or products_at's."""
    _check_part(part)
    override = _OVERRIDE.get()
    if override is not None and override[0] in (None, part):
        return override[1]
    return PRECISION[part]


def at_precision(part: str) -> Callable[[Callable], Callable]:
    """A decorator: fn, traced under `jax.default_matmul_precision(precision_of(part))`. Put it
    inside jax.jit, `jax.jit(at_precision("update")(f))`, so that the trace is in it; a part
    called inside another (the EM inside a method's update) is traced at its own precision."""
    _check_part(part)  # a bad part fails at decoration

    def decorate(fn: Callable) -> Callable:
        @functools.wraps(fn)
        def wrapped(*args, **kwargs):
            with jax.default_matmul_precision(precision_of(part)):
                return fn(*args, **kwargs)

        return wrapped

    return decorate


@contextlib.contextmanager
def products_at(precision: str, part: str | None = None) -> Iterator[None]:
    """Within it, `part` (every part if None) is traced at `precision` ("default": the backend's
    own, TF32 on recent NVIDIA GPUs; "highest"; or any value jax.default_matmul_precision takes)
    instead of the policy's. JAX's own setting is changed with it, which is part of every jit's
    cache key, so a program traced outside is traced again inside rather than reused (the
    programs that code keeps itself, such as rollout's shared physics, are jits too). For
    measurements (sweeps/precision.py)."""
    if part is not None:
        _check_part(part)
    token = _OVERRIDE.set((part, precision))
    try:
        with jax.default_matmul_precision(precision):
            yield
    finally:
        _OVERRIDE.reset(token)


def round_mantissa(x: jax.Array, bits: int = TF32_MANTISSA_BITS) -> jax.Array:
    """x rounded to `bits` explicit mantissa bits, to nearest with ties to even, as float32.
    x [...] float32 -> [...] float32; other dtypes are returned as they are. Infinities and NaN
    stay what they are; a finite value rounds to infinity only past float32's largest at `bits`."""
    if x.dtype != jnp.float32 or bits >= FLOAT32_MANTISSA_BITS:
        return x
    drop = FLOAT32_MANTISSA_BITS - bits
    u = lax.bitcast_convert_type(x, jnp.uint32)
    lsb = (u >> drop) & jnp.uint32(1)  # the last kept bit: ties go to the even neighbour
    rounded = (u + jnp.uint32((1 << (drop - 1)) - 1) + lsb) & jnp.uint32(~((1 << drop) - 1) & 0xFFFFFFFF)
    return jnp.where(jnp.isfinite(x), lax.bitcast_convert_type(rounded, jnp.float32), x)


# Primitives whose body is evaluated inline (a call of a jaxpr under another name) and those that
# are re-bound with their bodies transformed (control flow: the body runs many times).
_INLINE = ("jit", "pjit", "closed_call", "core_call", "custom_jvp_call", "custom_vjp_call", "custom_vjp_call_jaxpr",
           "remat", "checkpoint")


def _closed(jaxpr_like):
    from jax.extend.core import ClosedJaxpr

    return jaxpr_like if isinstance(jaxpr_like, ClosedJaxpr) else ClosedJaxpr(jaxpr_like, ())


def _inner_jaxpr(params: dict):
    for name in ("jaxpr", "call_jaxpr", "fun_jaxpr"):
        if name in params:
            return _closed(params[name])
    raise NotImplementedError(f"no body found in {sorted(params)}")


def _transformed(closed, bits: int):
    """The ClosedJaxpr of `closed` with its products rounded, for re-binding a control-flow primitive."""
    from jax.extend.core import ClosedJaxpr

    if not isinstance(closed, ClosedJaxpr):
        raise NotImplementedError(f"with_rounded_products: a body of type {type(closed).__name__}")
    avals = [jax.ShapeDtypeStruct(a.shape, a.dtype, weak_type=a.weak_type) for a in closed.in_avals]
    return jax.make_jaxpr(functools.partial(_evaluate, closed.jaxpr, closed.consts, bits))(*avals)


def _transform_param(value, bits: int):
    from jax.extend.core import ClosedJaxpr

    if isinstance(value, ClosedJaxpr):
        return _transformed(value, bits)
    if isinstance(value, tuple) and value and all(isinstance(v, ClosedJaxpr) or v is None for v in value):
        parts = [None if v is None else _transformed(v, bits) for v in value]
        return type(value)(*parts) if hasattr(value, "_fields") else tuple(parts)  # a NamedTuple stays one
    return value


def _evaluate(jaxpr, consts, bits: int, *args):
    """Evaluate `jaxpr` on args with both operands of every dot_general rounded to `bits`."""
    from jax.extend.core import Literal

    env = {}

    def read(v):
        return v.val if isinstance(v, Literal) else env[v]

    for var, value in zip(jaxpr.constvars, consts):
        env[var] = value
    for var, value in zip(jaxpr.invars, args):
        env[var] = value
    for eqn in jaxpr.eqns:
        values = [read(v) for v in eqn.invars]
        name = eqn.primitive.name
        if name == "dot_general":
            values = [round_mantissa(jnp.asarray(v), bits) for v in values]
            out = eqn.primitive.bind(*values, **eqn.params)
        elif name in _INLINE:
            inner = _inner_jaxpr(eqn.params)
            out = _evaluate(inner.jaxpr, inner.consts, bits, *values)
        else:
            params = {k: _transform_param(v, bits) for k, v in eqn.params.items()}
            out = eqn.primitive.bind(*values, **params)
        outs = out if eqn.primitive.multiple_results else [out]
        for var, value in zip(eqn.outvars, outs):
            env[var] = value
    return [read(v) for v in jaxpr.outvars]


def with_rounded_products(fn: Callable, bits: int = TF32_MANTISSA_BITS) -> Callable:
    """fn with both operands of every matrix product (lax.dot_general: matmul, einsum, tensordot)
    rounded to `bits` mantissa bits before the product, which is then summed in float32: what a
    GPU's default TF32 products compute (bits=10), on any machine. Loops, conditionals and nested
    jits are followed; LAPACK-style decompositions (cholesky, qr, eigh, svd, triangular_solve) are
    left as they are, as cuSOLVER computes them in float32 whatever JAX's matmul precision.
    Jittable: `jax.jit(with_rounded_products(f))`."""

    @functools.wraps(fn)
    def wrapped(*args, **kwargs):
        closed, out_shape = jax.make_jaxpr(functools.partial(fn, **kwargs), return_shape=True)(*args)
        leaves = jax.tree_util.tree_leaves(args)
        out = _evaluate(closed.jaxpr, closed.consts, bits, *leaves)
        return jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(out_shape), out)

    return wrapped
