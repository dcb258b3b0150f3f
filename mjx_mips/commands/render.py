"""See the motion: a GIF (and an mp4) and a filmstrip PNG of a run's search distribution, at the
start of the search and at its end (the run's checkpoint), or every N iterations, with the targets drawn.

    python sweeps/render.py runs/viapoint/mi_em/seed0              # -> <run>/render.gif, render.png
    python sweeps/render.py runs/reach7/mi_em/seed0 --samples 6 --out results/render
    python sweeps/render.py runs/viapoint/mi_em/seed0 --mp4 --iterations 10   # iterations 0, 10, 20, ...

Each frame draws the mean trajectory's arm (opaque) and `--samples` sampled ones (translucent),
simulated with the search's own MJX rollout, the targets as red spheres and the mean's end-effector
path so far. The GIF shows the start distribution, then the final one; the filmstrip has both
as rows of `--frames` stills. Rendering is MuJoCo's offscreen `mujoco.Renderer`, on the OpenGL
backend mjx_mips.gl finds (MUJOCO_GL if set, else a display's, else EGL, then OSMesa; none: exit
status 7 and one line naming what to install). With --out the files are named
<task>-<label>-seed<k>.*, so runs rendered into one folder keep theirs; every file is renamed
into place whole once all are made.

--mp4 also writes <stem>.mp4 (H.264, yuv420p, at the control rate / --every) through
imageio-ffmpeg (`pip install -e ".[video]"`), whose wheel carries its own ffmpeg binary, so no
system ffmpeg is needed (mediapy would need one on PATH, and IPython).

--iterations N draws the distribution after 0, N, 2N, ... iterations and after the checkpoint's,
one filmstrip row each. A run folder keeps only its last checkpoint, so the distributions before it
are made again: the search is re-run from the run's own settings (iteration i uses the key
fold_in(PRNGKey(seed), i), so the same program on the same machine retraces the run; a run made
as one of n_seeds vmapped seeds is re-run as that many, since a one-seed program rounds
differently), and the re-run's distribution at the checkpoint's iteration is compared with the
checkpoint; the line printed says whether they agree bitwise, or by how much they differ
(another machine or JAX version can round differently, and the search amplifies it). This keeps
run folders as they are (no checkpoint per iteration, no change to the store), at the cost of
re-running the iterations (about as long as the run took).
"""
from __future__ import annotations

import pathlib
import sys

from mjx_mips import gl
from mjx_mips.commands.common import (CANNOT_WRITE, Parser, Refused, fail, non_negative, open_run, positive, require_physics,
                                      run_name)
from mjx_mips.experiment import interrupts
from mjx_mips.motion.render import MAX_SIZE, checkpoints, filmstrip, render_frames, rerun, trajectories, write_outputs

NO_GL = 7  # exit status: no OpenGL backend works here (the line names what to install)


def main(argv=None) -> int:
    p = Parser(description=__doc__.splitlines()[0])
    p.add_argument("run", help="a run folder <out>/<task>/<label>/seed<k> with a checkpoint")
    p.add_argument("--samples", type=non_negative, default=4, help="sampled trajectories drawn besides the mean")
    p.add_argument("--frames", type=positive, default=6, help="stills per row of the filmstrip")
    p.add_argument("--every", type=positive, default=2, help="render every n-th record")
    p.add_argument("--size", type=int, nargs=2, default=(360, 480), metavar=("H", "W"), help="frame size in pixels")
    p.add_argument("--iterations", type=positive, default=None, metavar="N",
                   help="draw the distribution every N iterations (re-running the search), not only start and end")
    p.add_argument("--mp4", action="store_true", help="also write <stem>.mp4 (needs imageio-ffmpeg: pip install -e '.[video]')")
    p.add_argument("--out", default=None, help="folder of render.gif / render.png (default: the run folder)")
    try:
        a = p.parse(argv)
        if min(a.size) < 16:
            raise Refused(f"argument --size: need H and W >= 16 (got {a.size[0]} {a.size[1]})")
        if a.mp4:
            try:
                import imageio_ffmpeg  # noqa: F401
            except ImportError:
                raise Refused("--mp4 needs imageio-ffmpeg: pip install -e '.[video]' (or pip install imageio-ffmpeg)") from None
        if max(a.size) > MAX_SIZE:
            raise Refused(f"argument --size: need H and W <= {MAX_SIZE} (got {a.size[0]} {a.size[1]})")
        run = open_run(a.run)  # imports no mujoco: its GL backend is still open
        gl.choose()  # before mujoco is imported (MuJoCo reads MUJOCO_GL then)
        require_physics(run, a.run)
    except gl.NoGL as e:
        return fail(Refused(str(e), NO_GL))
    except Refused as e:
        return fail(e)
    folder, task = pathlib.Path(a.run), run.task
    wanted = checkpoints(run.iteration, a.iterations)
    if a.iterations is None:
        promps = {0: run.initial_promp, run.iteration: run.promp}
    else:
        promps, diff, same_rewards = rerun(run, wanted)
        promps[run.iteration] = run.promp  # the checkpoint itself, whatever the re-run gave
        agree = "bitwise" if diff == 0.0 else f"to max |d mu_w| = {diff:.2g}"
        print(f"re-ran {run.iteration} iterations of {run_name(run)}: the distribution at the checkpoint agrees {agree}; "
              f"mean-trajectory rewards {'equal' if same_rewards else 'differ from'} metrics.jsonl's", file=sys.stderr)
    rows = [render_frames(task.at_iteration(i), trajectories(task, promps[i], a.samples), a.every, tuple(a.size)) for i in wanted]
    out = pathlib.Path(a.out) if a.out else folder
    stem = run_name(run).replace("/", "-") if a.out else "render"  # <task>-<label>-seed<k>: one name per run
    frames = [f for row in rows for f in row]
    interrupts.check()  # a signal recorded during a lazy import: stop before writing anything
    try:
        out.mkdir(parents=True, exist_ok=True)
        write_outputs(out, stem, frames, filmstrip(rows, a.frames), ms=int(1000 * task.control_dt * a.every),
                      mp4_fps=1.0 / (task.control_dt * a.every) if a.mp4 else None)
    except OSError as e:
        print(f"error: cannot write into {out}: {e.strerror or e}", file=sys.stderr)
        return CANNOT_WRITE
    kinds = ".gif, .mp4 and .png" if a.mp4 else ".gif and .png"
    print(f"{out / stem}{kinds}: {task.name}, rows after {', '.join(map(str, wanted))} iterations (top to bottom)")
    return 0

