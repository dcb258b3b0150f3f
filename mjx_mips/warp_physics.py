"""MuJoCo Warp physics for the rollout engine (`physics=warp`): all K episodes of a batch as one call.

    fn = physics(m, layout, substeps)          # mujoco.MjModel m, checked by rollout.check_model
    q, v, ee, pen = fn(q0, ctrl)               # q0 [K, D], ctrl [K, T, nu] -> as rollout._simulate

What a call does: one `warp.jax_callable` (Warp's JAX FFI) runs the whole episode of every world
on MuJoCo Warp data of K worlds kept here (one per model, K and T), recording what
rollout._simulate records, from the same states and in the same order:
  q[:, t], v[:, t]   the state after control step t (record 0: the initial state, at rest: the
                     controlled joints at q0, the rest at the model's qpos0);
  ee[:, t]           the site of record t, read after the first substep that starts from it
                     (`mujoco_warp.step` computes the kinematics of the state it starts from, as
                     mj_step does); ee[:, T-1] from `mujoco_warp.kinematics` of the last state;
  pen[:, t]          the largest, over the substeps of control step t, summed penetration depth
                     of the contacts each substep detected at its start (0 at record 0).
Control step t (1 .. T-1) holds ctrl[:, t] for `substeps` steps. The data are reset at the
start of every call, so a call is a function of its inputs alone.

Why this route and not MJX's drop-in `impl="warp"` (mujoco.mjx.put_model(m, impl="warp")): the
drop-in makes one FFI call per physics step, every field of mjx.Data a buffer of it, inside
XLA's loop, and measured on an H100 (2026-12-14) it ran 8x slower than MJX's JAX implementation
at K = 65536. Here the episode is one call: on a GPU Warp captures it as one CUDA graph
(graph mode WARP_STAGED: inputs and outputs go through staging buffers of Warp's own, so the
graph is replayed whatever buffers XLA hands the call); on the CPU Warp launches the kernels
one by one (Warp's CPU device: for development and the tests; slow, ~10^4 launches an episode).

Contacts: MuJoCo Warp lists the contacts of all worlds in one buffer (naconmax = K * nconmax,
each contact with its world id). A model that can have no contact gets no contact buffer, one
that can have no constraint row no rows either, and the disable flags that skip their kernels
(mjx_mips.unused_physics.lean); any other MuJoCo Warp's default sizes. A world whose contacts or
constraint rows overflowed them (a buffer's bit of its `overflow` flags) gets NaN positions
from that record on: it counts as diverged (Rollout.finite), never as a silently wrong path. The per-world sum of
penetrations is an atomic float sum, made run-to-run deterministic on a GPU (Warp's
`deterministic` module option); on the CPU kernels run serially, so runs repeat bitwise.

The data of every (model, K, T) stay allocated for the life of the process (about 19 kB a world
with contact buffers, far less without). Needs warp-lang and mujoco-warp
(`pip install -e ".[warp]"`): `missing()` says what is absent, `check_model` what of a model
MuJoCo Warp cannot simulate. Warp's kernels compile on first use into Warp's own kernel cache
($WARP_CACHE_PATH, default ~/.cache/warp), once per machine.
"""
from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib.util
import os
import sys
import tempfile
from typing import Callable

import numpy as np

from mjx_mips import unused_physics
from mjx_mips.validation import ConfigError

INSTALL = 'pip install -e ".[warp]"'
PACKAGES = (("warp-lang", "warp"), ("mujoco-warp", "mujoco_warp"))  # (distribution, module)

# How a GPU runs an episode: Warp captures it as one CUDA graph against staging buffers of its own
# ("staged", the default), or against XLA's buffers, recaptured when they move ("warp"), or
# launches it kernel by kernel ("none"). $MJX_MIPS_WARP_GRAPH picks another, for measurements.
GRAPH_MODES = {"staged": "WARP_STAGED", "warp": "WARP", "none": "NONE"}
init_message: str | None = None  # what Warp's native code printed when it started (e.g. no CUDA driver)
_EPISODES: dict[tuple, Callable] = {}  # FFI callables by (model fingerprint, layout, substeps, K, T, device)


def missing() -> str | None:
    """Why physics=warp cannot run in this Python (one line naming the absent packages and the
    install command), or None. Looks the packages up without importing them."""
    absent = [dist for dist, module in PACKAGES if importlib.util.find_spec(module) is None]
    if not absent:
        return None
    return f"needs {' and '.join(absent)}, not installed here: {INSTALL}"


def unavailable() -> str | None:
    """Why physics=warp cannot run on JAX's default device here (`missing`, or Warp without a
    device for it), or None. Starts Warp where it is installed."""
    try:
        _device()
    except ConfigError as e:
        return e.allowed
    return None


@contextlib.contextmanager
def _native_output_kept():
    """Send what native code writes to stdout and stderr (file descriptors 1 and 2) into
    `init_message` instead: Warp's runtime prints a warning there on a machine without a CUDA
    driver, which on the CPU is expected and would break every command's one-line contract."""
    global init_message
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    with tempfile.TemporaryFile() as tmp:
        try:
            os.dup2(tmp.fileno(), 1)
            os.dup2(tmp.fileno(), 2)
            yield
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
            tmp.seek(0)
            init_message = "; ".join(line.strip() for line in tmp.read().decode(errors="replace").splitlines() if line.strip()) or None


def _modules():
    """(warp, mujoco_warp), started (`_started`); ConfigError naming what is missing (`missing`)."""
    why = missing()
    if why:
        raise ConfigError("physics", "warp", why)
    return _started()


@functools.lru_cache(maxsize=None)
def _started():
    """(warp, mujoco_warp), Warp started without its greeting and per-module load lines."""
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING  # no greeting, no "Module ... load" line per kernel module
    with _native_output_kept():
        wp.init()
    import mujoco_warp as mjw

    return wp, mjw


def _device():
    """The Warp device of JAX's default device (a GPU JAX sees needs a CUDA device Warp sees, the
    CPU a Warp built with its CPU backend). Raises ConfigError naming what is missing."""
    import jax

    wp, _ = _modules()
    dev = jax.devices()[0]
    if dev.platform == "cpu":
        if not wp.is_cpu_available():
            raise ConfigError("physics", "warp", "this Warp has no CPU backend (warp/bin/warp-clang.so): JAX runs on the CPU")
        return wp.get_device("cpu")
    if dev.platform != "gpu" or not wp.is_cuda_available():
        raise ConfigError("physics", "warp", f"JAX runs on {dev.device_kind} ({dev.platform}) but Warp sees no CUDA device"
                          + (f" ({init_message})" if init_message else ""))
    return wp.get_cuda_device(dev.id)


def check_model(task, m) -> None:
    """Raise ConfigError (one line, a ValueError) naming what of task's model m MuJoCo Warp cannot
    simulate, in MuJoCo Warp's words (e.g. "['mjSENS_...'] not supported."), or the packages
    that are missing (`missing`)."""
    wp, mjw = _modules()
    try:
        with wp.ScopedDevice("cpu"):
            mjw.put_model(unused_physics.lean(m))
    except (NotImplementedError, ValueError) as e:
        what = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise ConfigError("physics", "warp", f"MuJoCo Warp {mjw.__version__} cannot simulate task {task.name!r}: "
                          f"{what.rstrip('.')}") from None


def graph_mode() -> str:
    """The GPU's graph mode (GRAPH_MODES' key): $MJX_MIPS_WARP_GRAPH, default "staged". Raises
    ConfigError for another value."""
    mode = os.environ.get("MJX_MIPS_WARP_GRAPH", "staged")
    if mode not in GRAPH_MODES:
        raise ConfigError("MJX_MIPS_WARP_GRAPH", mode, f"choose one of {', '.join(GRAPH_MODES)}")
    return mode


@functools.lru_cache(maxsize=None)
def _kernels():
    """The few kernels of this module: the episode's start, controls, records and contact depths."""
    wp, _ = _modules()
    # No gradients here; atomic sums run-to-run deterministic on a GPU.
    wp.set_module_options({"enable_backward": False, "deterministic": wp.DeterministicMode.RUN_TO_RUN})

    @wp.kernel
    def start(q0: wp.array2d(dtype=float), qpos_adr: wp.array(dtype=int), qpos: wp.array2d(dtype=float),
              qvel: wp.array2d(dtype=float), q: wp.array3d(dtype=float), v: wp.array3d(dtype=float),
              pen: wp.array2d(dtype=float)):
        w = wp.tid()  # world w, just reset: the controlled joints to q0[w], record 0, no penetration yet
        for j in range(qpos_adr.shape[0]):
            qpos[w, qpos_adr[j]] = q0[w, j]
        for i in range(qpos.shape[1]):
            q[w, 0, i] = qpos[w, i]
        for i in range(qvel.shape[1]):
            v[w, 0, i] = qvel[w, i]
        for t in range(pen.shape[1]):
            pen[w, t] = 0.0

    @wp.kernel
    def controls(ctrl: wp.array3d(dtype=float), t: int, data_ctrl: wp.array2d(dtype=float)):
        w, a = wp.tid()
        data_ctrl[w, a] = ctrl[w, t, a]

    @wp.kernel
    def site(site_xpos: wp.array2d(dtype=wp.vec3), site_id: int, t: int, ee: wp.array3d(dtype=float)):
        w = wp.tid()
        p = site_xpos[w, site_id]
        for i in range(3):
            ee[w, t, i] = p[i]

    @wp.kernel
    def contact_depth(nacon: wp.array(dtype=int), dist: wp.array(dtype=float), worldid: wp.array(dtype=int),
                      depth: wp.array(dtype=float)):
        c = wp.tid()  # contact c of all worlds' list, valid below nacon
        if c < nacon[0]:
            wp.atomic_add(depth, worldid[c], wp.max(-dist[c], 0.0))

    @wp.kernel
    def deepest(t: int, first: int, depth: wp.array(dtype=float), pen: wp.array2d(dtype=float)):
        w = wp.tid()  # record t's penetration: the largest of its substeps' sums
        if first == 1:
            pen[w, t] = depth[w]
        else:
            pen[w, t] = wp.max(pen[w, t], depth[w])
        depth[w] = 0.0

    @wp.kernel
    def record(qpos: wp.array2d(dtype=float), qvel: wp.array2d(dtype=float), overflow: wp.array(dtype=int),
               buffers: int, t: int, q: wp.array3d(dtype=float), v: wp.array3d(dtype=float)):
        w = wp.tid()  # record t of world w; NaN positions once one of its buffers overflowed (diverged)
        for i in range(qpos.shape[1]):
            q[w, t, i] = qpos[w, i]
            if overflow[w] & buffers != 0:
                q[w, t, i] = wp.nan
        for i in range(qvel.shape[1]):
            v[w, t, i] = qvel[w, i]

    return start, controls, site, contact_depth, deepest, record


def _episodes(m, layout, substeps: int, K: int, T: int) -> Callable:
    """The FFI callable (q0 [K, D], ctrl [K, T, nu]) -> (q, v, ee, pen) of model m (the module
    docstring), made once per (model, layout, substeps, K, T, device)."""
    from mjx_mips.backend import model_fingerprint

    wp, mjw = _modules()
    device = _device()
    key = (model_fingerprint(m), layout, substeps, K, T, str(device), graph_mode())
    if key in _EPISODES:
        return _EPISODES[key]
    start, controls, site, contact_depth, deepest, record = _kernels()
    lean = unused_physics.lean(m)  # the collision and constraint kernels off where m has no use for them
    contacts = unused_physics.contacts_possible(m)
    with wp.ScopedDevice(device):
        model = mjw.put_model(lean)
        model.opt.warn_overflow = 0  # no line per step: overflowed buffers make NaN records, iteration limits are the model's
        # No contact buffers where no contact can happen, and where no constraint row can, the
        # smallest row buffer: the flags of `lean` skip their kernels. One row, not none: with
        # njmax = 0 MuJoCo Warp 4.0.0's step leaves the arm's acceleration wrong, whether or not
        # the constraint flag is set (0.50 rad off MuJoCo C on viapoint after 50 steps, 4e-8 with
        # njmax >= 1; tests/test_warp.py holds every physics task to MuJoCo C).
        sizes = ({} if contacts else {"nconmax": 0}) | ({} if unused_physics.constraint_rows_possible(m) else {"njmax": 1})
        data = mjw.make_data(lean, nworld=K, **sizes)
        qpos_adr = wp.array(np.asarray(layout.qpos_adr, np.int32), dtype=int)
        depth = wp.zeros(K, dtype=float)
    nu = m.nu
    # The overflow bits of buffers (contacts, constraint rows, ...). The solver's and line
    # search's iteration limits set bits too; those are MuJoCo's own stopping rule, as in MJX.
    buffers = int(mjw.OverflowType.ALL) & ~int(mjw.OverflowType.ITERATIONS | mjw.OverflowType.LS_ITERATIONS)

    def episode(q0: wp.array2d(dtype=float), ctrl: wp.array3d(dtype=float), q: wp.array3d(dtype=float),
                v: wp.array3d(dtype=float), ee: wp.array3d(dtype=float), pen: wp.array2d(dtype=float)):
        mjw.reset_data(model, data)
        wp.launch(start, dim=K, inputs=[q0, qpos_adr, data.qpos, data.qvel], outputs=[q, v, pen])
        for t in range(1, T):
            wp.launch(controls, dim=(K, nu), inputs=[ctrl, t], outputs=[data.ctrl])
            for s in range(substeps):
                mjw.step(model, data)
                if s == 0:
                    wp.launch(site, dim=K, inputs=[data.site_xpos, layout.site, t - 1], outputs=[ee])
                if contacts:
                    wp.launch(contact_depth, dim=data.naconmax, inputs=[data.nacon, data.contact.dist, data.contact.worldid],
                              outputs=[depth])
                    wp.launch(deepest, dim=K, inputs=[t, int(s == 0)], outputs=[depth, pen])
            wp.launch(record, dim=K, inputs=[data.qpos, data.qvel, data.overflow, buffers, t], outputs=[q, v])
        mjw.kinematics(model, data)
        wp.launch(site, dim=K, inputs=[data.site_xpos, layout.site, T - 1], outputs=[ee])

    # The FFI target is named after the function: one name per key, the same in every process.
    episode.__name__ = episode.__qualname__ = "episode_" + hashlib.sha1(repr(key).encode()).hexdigest()[:16]
    graph = getattr(wp.JaxCallableGraphMode, GRAPH_MODES[graph_mode()] if device.is_cuda else "NONE")
    fn = wp.jax_callable(episode, num_outputs=4, graph_mode=graph, vmap_method="sequential",
                         output_dims={"q": (K, T, m.nq), "v": (K, T, m.nv), "ee": (K, T, 3), "pen": (K, T)})
    _EPISODES[key] = fn
    return fn


def physics(m, layout, substeps: int) -> Callable:
    """(q0 [K, D], ctrl [K, T, nu]) -> (q [K, T, nq], v [K, T, nv], ee [K, T, 3], pen [K, T]) of
    model m through MuJoCo Warp, traceable (the episodes of each (K, T) are made when first traced)."""
    import jax.numpy as jnp

    def fn(q0, ctrl):
        K, T = ctrl.shape[0], ctrl.shape[1]
        return tuple(_episodes(m, layout, substeps, K, T)(q0.astype(jnp.float32), ctrl.astype(jnp.float32)))

    return fn
