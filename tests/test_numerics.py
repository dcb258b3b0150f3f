"""The numerical policy (mjx_mips.numerics): every part's products at the stated precision, the
TF32 emulation against an independent float64 rounding, and the update that exploded on a GPU
(mi_em_cond at K = 4096, TF32 products) iterated 300 times under emulated TF32 from a converged
covariance: finite and PSD throughout.

Tolerances. A float32 dot product of n terms is within n * eps32 * sum |a_i b_i| of the exact
one; rounding to a 10-bit mantissa moves a value by at most 2**-11 of itself.
"""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_mips import numerics
from mjx_mips import promp as pm
from mjx_mips.linalg import make_spd
from mjx_mips.methods import make_method
from mjx_mips.methods.base import Batch
from mjx_mips.mi import MISettings

EPS32 = float(np.finfo(np.float32).eps)


def _rounded_f64(x: np.ndarray, bits: int) -> np.ndarray:
    """x rounded to `bits` mantissa bits, to nearest, ties to even, in float64 (np.rint rounds half to even)."""
    m, e = np.frexp(np.asarray(x, np.float64))  # x = m 2**e, 0.5 <= |m| < 1: m carries bits + 1 significant bits
    return np.ldexp(np.rint(np.ldexp(m, bits + 1)), e - bits - 1)


def test_round_mantissa_is_round_to_nearest_even():
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.normal(size=2000) * 10.0 ** rng.integers(-30, 30, 2000),
                        1 + np.arange(-8, 9) * 2.0**-11,  # ties and their neighbours at 10 bits
                        [0.0, -0.0, 1.0, -3.0, 3.4e38]]).astype(np.float32)
    for bits in (10, 7, 16):
        got = np.asarray(numerics.round_mantissa(jnp.asarray(x), bits), np.float64)
        want = _rounded_f64(x, bits)
        ok = np.abs(want) <= np.finfo(np.float32).max  # past float32's top the rounding is to infinity
        np.testing.assert_array_equal(got[ok], want[ok])
        assert np.all(np.abs(got[ok] - x[ok]) <= 2.0 ** -(bits + 1) * np.abs(x[ok]))
    special = jnp.asarray([np.inf, -np.inf, np.nan], jnp.float32)
    out = np.asarray(numerics.round_mantissa(special))
    assert out[0] == np.inf and out[1] == -np.inf and np.isnan(out[2])
    assert numerics.round_mantissa(jnp.arange(3)).dtype == jnp.int32  # other dtypes pass through


def test_rounded_products_round_every_operand_also_in_loops_and_branches():
    rng = np.random.default_rng(1)
    A, B = (jnp.asarray(rng.normal(size=(6, 6)), jnp.float32) for _ in range(2))

    def f(a, b):
        c = a @ b
        looped = jax.lax.scan(lambda x, _: (x @ a, None), c, None, length=2)[0]
        branched = jax.lax.cond(a[0, 0] > -10, lambda: jnp.einsum("ij,jk->ik", looped, b), lambda: looped)
        counted = jax.lax.while_loop(lambda s: s[0] < 1, lambda s: (s[0] + 1, s[1] @ a), (0, branched))[1]
        return c, counted, jnp.linalg.eigh(a @ a.T)[0]

    got = jax.jit(numerics.with_rounded_products(f))(A, B)
    r = lambda x: _rounded_f64(np.asarray(x, np.float32), 10)  # noqa: E731
    c = r(A) @ r(B)
    np.testing.assert_allclose(np.asarray(got[0]), c, rtol=0, atol=6 * EPS32 * (np.abs(r(A)) @ np.abs(r(B))).max())
    x = np.asarray(got[0], np.float32)
    for step in (lambda x: r(x) @ r(A), lambda x: r(x) @ r(A), lambda x: r(x) @ r(B), lambda x: r(x) @ r(A)):
        x = step(x).astype(np.float32)  # each product of the program, its operands rounded
    np.testing.assert_allclose(np.asarray(got[1]), x, rtol=1e-4, atol=1e-4 * np.abs(x).max())
    plain = f(A, B)
    assert np.abs(np.asarray(plain[1]) - x).max() > 10 * np.abs(np.asarray(got[1]) - x).max()  # it did round
    # decompositions are not products: the eigenvalues of the (rounded) product agree to float32 rounding
    want = np.linalg.eigvalsh(r(A) @ r(A).T)
    np.testing.assert_allclose(np.asarray(got[2]), want, rtol=0, atol=1e-5 * np.abs(want).max())


def _precisions(fn, *args):
    jaxpr = jax.make_jaxpr(fn)(*args)
    found = []

    def walk(j):
        for e in j.eqns:
            if e.primitive.name == "dot_general":
                found.append(e.params["precision"])
            for v in e.params.values():
                if hasattr(v, "jaxpr"):
                    walk(v.jaxpr)

    walk(jaxpr.jaxpr)
    return found


def test_every_part_is_traced_at_the_policys_precision_whatever_the_callers():
    x = jnp.ones((3, 3))
    matmul = numerics.at_precision("em")(lambda a: a @ a)
    highest = (jax.lax.Precision.HIGHEST, jax.lax.Precision.HIGHEST)
    with jax.default_matmul_precision("bfloat16"):  # a caller's own setting does not leak in
        assert _precisions(matmul, x) == [highest]
    with numerics.products_at("default", part="em"):  # the measurement's override, for one part
        assert _precisions(matmul, x) in ([None], [(jax.lax.Precision.DEFAULT, jax.lax.Precision.DEFAULT)])
        assert numerics.precision_of("mi") == numerics.PRECISION["mi"]
    assert set(numerics.PRECISION.values()) == {"highest"}
    with pytest.raises(ValueError, match="part='physic': choose one of physics, trajectories, mi, reps, em, conditional, update"):
        numerics.at_precision("physic")
    # the library's own homes: the EM, the conditional, the search's update
    from mjx_mips import em

    promp = pm.make_promp(10, 3, 2, 1.0)
    Y = jnp.zeros((4, 10, 2))
    with jax.default_matmul_precision("bfloat16"):
        found = _precisions(lambda p, y: em.em_step(p, y, jnp.ones((4, 10))), promp, Y)
        assert found and all(p == highest for p in found)
        found = _precisions(lambda a, b: pm.keep_conditional(a, b, jnp.arange(10) < 4)[0], promp, promp)
        assert found and all(p == highest for p in found)


# --------------------------------------------------------------------------- the GPU failure, emulated
T, F, D, K = 30, 6, 2, 128
T_VIA = 15


def _converged_promp(seed: int = 0) -> pm.ProMP:
    """A ProMP whose distribution at the via-point's timesteps has converged to 1e-8 of the rest's
    variance (the directions that move them, rotated back; make_spd then raises them to its floor,
    1e-6 of the mean variance), with random correlations elsewhere."""
    rng = np.random.default_rng(seed)
    promp = pm.make_promp(T, F, D, 1.0, weight_std=0.3)
    relevant = np.abs(np.arange(T) - T_VIA) <= 2
    V, keep = (np.asarray(x) for x in pm.relevant_directions(promp.phi, jnp.asarray(relevant), 0.01))
    U = np.kron(np.eye(D), V.astype(np.float64))
    var = np.where(np.tile(keep, D), 1e-8, 1.0) * 0.09
    A = rng.normal(size=(D * F, D * F)) * 0.2
    mix = np.eye(D * F) + np.where(np.tile(keep, D)[:, None] | np.tile(keep, D)[None, :], 0.0, A)  # b with b only
    S = U @ (mix * var) @ (mix * var).T @ U.T / var.max() + 1e-12 * np.eye(D * F)
    # as every update returns it: SPD, eigenvalues at least 1e-6 of the mean variance (make_spd)
    return promp._replace(Sigma_w=make_spd(jnp.asarray(S, jnp.float32)), mu_w=jnp.asarray(rng.normal(size=D * F) * 0.1, jnp.float32))


def _tell(method, mi: MISettings):
    target = jnp.asarray([0.3, -0.2], jnp.float32)

    def tell(state, key):
        W, state = method.ask(key, state)
        Y = pm.trajectories(W, state.promp.phi)
        effort = jnp.sum(jnp.diff(Y, 2, axis=1) ** 2, axis=(1, 2))
        rewards = jnp.zeros((K, T)).at[:, T_VIA].set(-jnp.sum((Y[:, T_VIA] - target) ** 2, -1)).at[:, -1].add(-1e-3 * effort)
        R = jnp.sum(rewards, 1)
        valid = jnp.ones(K, bool)
        null = mi.null(Y, R, valid) if method.needs_null else None
        batch = Batch(W, Y, rewards, R, valid, mi.profile(Y, R, valid), mi.independence_level(K, D), null)
        return method.tell(state, batch)

    return tell


@pytest.mark.parametrize("memory", ["max", "test"])
def test_mi_em_cond_under_emulated_tf32_stays_finite_and_psd_for_300_updates(memory):
    """The failure of the H200 run at K = 4096 (sigma_trace 2.4 -> 7320 in two updates, then NaN),
    here in miniature: from a covariance converged to 1e-8 at the relevant timesteps, every product
    rounded to TF32's 10-bit mantissa. The conditional as it was exploded in 20-45 updates under
    this emulation (and stayed finite without it); bounded, the trace can only shrink or follow
    the fit, so it stays below the initial one's scale."""
    method = make_method("mi_em_cond", K, D * F, memory=memory)
    step = jax.jit(numerics.with_rounded_products(_tell(method, MISettings(n_bins=4))))
    state = method.init(_converged_promp())
    trace0 = float(jnp.trace(state.promp.Sigma_w))
    key = jax.random.PRNGKey(0)
    traces = []
    for i in range(300):
        state, info = step(state, jax.random.fold_in(key, i))
        S = np.asarray(state.promp.Sigma_w, np.float64)
        assert np.all(np.isfinite(S)) and np.all(np.isfinite(np.asarray(state.promp.mu_w))), i
        np.testing.assert_array_equal(S, S.T)
        assert np.linalg.eigvalsh(S).min() > 0, i
        assert float(info["cond_fallback"]) == 0, i
        traces.append(np.trace(S))
    assert max(traces) <= 2 * trace0, (trace0, max(traces))


@pytest.mark.slow
def test_the_precision_measurement_emulates_tf32_in_the_update_on_any_machine():
    """sweeps/precision.py's search at "tf32-emulated" really rounds the update's products (on a
    CPU "default" and "highest" are the same program): on viapoint_switch100 at K = 64, whose
    updates condition on relevant timesteps, both runs stay finite without a fallback, and their
    distributions part (a float32 update run twice is bitwise the same, so any difference is the
    rounding's)."""
    from mjx_mips.analysis.precision import EMULATED, search_rows
    from mjx_mips.tasks import get_task

    rows = search_rows(get_task("viapoint_switch100"), "mi_em_cond", 64, 3, precisions=("highest", EMULATED))
    assert [r["precision"] for r in rows] == ["highest", EMULATED]
    for r in rows:
        assert r["iterations_run"] == 3 and r["first_non_finite"] is None and np.isfinite(r["sigma_trace_last"]), r
        assert r["cond_fallbacks"] == 0, r
    assert rows[0]["sigma_trace_last"] != rows[1]["sigma_trace_last"], rows
