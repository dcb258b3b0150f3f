"""What a model's simulation can leave out, decided from the model alone, so that every task (a
new one too) gets it without a setting: the collision pipeline where no two geoms can ever touch,
the constraint pipeline where no constraint row can ever exist.

    contacts_possible(m)      -> bool: a <pair>, or two geoms of different bodies whose contype / conaffinity match
    constraint_rows_possible(m) -> bool: contacts, an equality, a limited joint or tendon, a friction loss
    lean(m)                   -> a copy of MjModel m with MuJoCo's disable flags set for what it never uses

Both simulations build from `lean(m)` (mjx_mips.rollout's MJX model, mjx_mips.warp_physics' MuJoCo
Warp model, which also gets no contact buffer where no contact is possible, and no constraint
rows where none is). Nothing the model can do is disabled, so the physics is the model's own: a
flag only skips work whose result is known to be empty. MJX's JAX implementation already sizes
its contacts and constraint rows from the model when it is put on the device, so for it the
flags change nothing but say so (the CPU profile in results/perf-notes.md: collision and
constraints 0 % of a step of the contact-free arms); MuJoCo Warp runs its collision and
constraint kernels whatever the sizes unless the flags are set.

The checks err on the side of simulating: contacts count as possible for any pair MuJoCo's
contype / conaffinity test lets through between geoms of different weld bodies, before its other
filters (parent-child, <exclude>, margins), which could only remove more.
"""
from __future__ import annotations

import copy

import numpy as np


def _flag(m, name: str) -> bool:
    import mujoco

    return bool(m.opt.disableflags & int(getattr(mujoco.mjtDisableBit, name)))


def contacts_possible(m) -> bool:
    """Whether MjModel m can ever have a contact: contacts not disabled, and an explicit <pair>,
    or two geoms on different weld bodies with (contype_a & conaffinity_b) or (contype_b &
    conaffinity_a) nonzero."""
    if _flag(m, "mjDSBL_CONTACT"):
        return False
    if m.npair:
        return True
    contype, conaffinity = np.asarray(m.geom_contype), np.asarray(m.geom_conaffinity)
    body = np.asarray(m.body_weldid)[np.asarray(m.geom_bodyid)]
    match = ((contype[:, None] & conaffinity[None, :]) | (contype[None, :] & conaffinity[:, None])) != 0
    return bool(np.any(match & (body[:, None] != body[None, :])))


def constraint_rows_possible(m) -> bool:
    """Whether MjModel m can ever have a constraint row (constraints not disabled): a contact
    (`contacts_possible`), an equality constraint, a limited joint or tendon, or a joint or
    tendon with friction loss, each unless its own disable flag is set."""
    if _flag(m, "mjDSBL_CONSTRAINT"):
        return False
    return (contacts_possible(m)
            or (m.neq > 0 and not _flag(m, "mjDSBL_EQUALITY"))
            or ((np.any(m.jnt_limited) or np.any(m.tendon_limited)) and not _flag(m, "mjDSBL_LIMIT"))
            or ((np.any(m.dof_frictionloss > 0) or np.any(m.tendon_frictionloss > 0)) and not _flag(m, "mjDSBL_FRICTIONLOSS")))


def lean(m):
    """A copy of MjModel m with mjDSBL_CONTACT set where no contact is possible and mjDSBL_CONSTRAINT
    where no constraint row is; m itself is left as it is."""
    import mujoco

    out = copy.copy(m)
    if not contacts_possible(m):
        out.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    if not constraint_rows_possible(m):
        out.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    return out
