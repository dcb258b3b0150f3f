"""e_t(t) over the iterations of a run of an MI method that remembers its relevance (mi_em_cond,
mi_em_mix): read off the run's kept checkpoints (keep_checkpoints=true), whose `state.inner` is
the method's memory: the running maximum of the debiased MI score (memory=max; e_t is that over
its peak) or e_t itself (memory=test): `methods.relevance_of_memory` (methods/_relevance.py).

    its, e = relevance_history(run_folder)    # its [N] (the iteration each checkpoint follows), e [N, T]
    heat_map(its, e, path, title, switch=S, targets=[t1, ...])    # the PNG renamed into place whole
"""
from __future__ import annotations

import pathlib

import numpy as np

from mjx_mips.experiment import store
from mjx_mips.experiment.packed import locate
from mjx_mips.experiment.store import KEPT_CHECKPOINTS, read_checkpoint


def relevance_history(run: pathlib.Path) -> tuple[np.ndarray, np.ndarray]:
    """-> (iterations [N], e [N, T]) of every kept checkpoint of the run, in order. Raises
    ValueError naming the folder when it kept none or its state has no remembered relevance."""
    from mjx_mips.methods import relevance_of_memory

    run = locate(run)  # a folder, or a run of a packed root (experiment/packed.py)
    paths = sorted((run / KEPT_CHECKPOINTS).glob("it*.npz"), key=lambda p: int(p.stem[2:]))
    if not paths:
        raise ValueError(f"{run}: no kept checkpoints (run it with keep_checkpoints=true)")
    params = store.experiment_of(store.read_run(run)).params
    its, rows = [], []
    for p in paths:
        ck = read_checkpoint(p)
        memory = ck.arrays.get("state.inner")
        if memory is None or np.ndim(memory) != 1:
            raise ValueError(f"{p}: its state holds no remembered relevance (a method with memory: mi_em_cond, mi_em_mix)")
        its.append(ck.iteration)
        rows.append(np.asarray(relevance_of_memory(params, np.asarray(memory, np.float32)), np.float64))
    return np.asarray(its), np.stack(rows)


def heat_map(its, e, path, title: str, switch: int | None = None, targets=(), threshold: float | None = None) -> None:
    """e [N, T] as an image: the phase of the movement across, the iteration down; the targets'
    records as ticks, the switch as a line, the threshold's contour (mi_em_cond's relevant set)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    its, e = np.asarray(its), np.asarray(e)
    T = e.shape[1]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    extent = (-0.5 / (T - 1), 1 + 0.5 / (T - 1), its[-1] + 0.5, its[0] - 0.5)
    im = ax.imshow(e, aspect="auto", cmap="viridis", vmin=0, vmax=1, extent=extent, interpolation="nearest")
    if threshold is not None:
        ax.contour(np.linspace(0, 1, T), its, e, levels=[threshold], colors="w", linewidths=0.8)
    for t in targets:
        ax.axvline(t / (T - 1), color="r", lw=0.6, ls=":")
    if switch is not None:
        ax.axhline(switch - 0.5, color="w", lw=1.0, ls="--")
    ax.set_xlabel("phase of the movement (record / (T - 1)); dotted: target records")
    ax.set_ylabel("iteration (state after that update)")
    ax.set_title(title, fontsize=9)
    fig.colorbar(im, ax=ax, label="e_t (remembered relevance)")
    fig.tight_layout()
    try:
        store.atomic_savefig(fig, pathlib.Path(path), dpi=110)  # a kill leaves the old picture or the new one
    finally:
        plt.close(fig)
