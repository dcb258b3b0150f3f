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
into place whole once all are made. Bounds the run's task sets (each refused in one line, status
2, before anything is rendered): --every below its records, --frames at most the frames a row has
(default 6 or fewer), --samples at most the arms the renderer's scene holds (~1600 on the planar arm).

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
from mjx_mips.commands.common import (CANNOT_WRITE, Parser, Refused, check_folder_out, in_path, one_line_refusals, open_run,
                                      out_path, positive, refuse_packed_default, require_physics, run_name, sample_count)
from mjx_mips.experiment import interrupts
from mjx_mips.motion.render import (MAX_GEOM, MAX_SIZE, checkpoints, filmstrip, frames_per_row, render_frames, rerun,
                                    sample_room, trajectories, write_outputs)

NO_GL = 7  # exit status: no OpenGL backend works here (the line names what to install)
FRAMES = 6  # stills per filmstrip row unless --frames says (fewer where --every leaves fewer)


def check_steps(a, task) -> None:
    """--every and --frames against the run's task, once the run is known and before anything is
    rendered: --every below the task's T records (records 0, every, ...: a step of T or more
    draws record 0 alone; 100000 overflowed the GIF's 16-bit frame time), --frames at most the
    frames a row has (more would repeat frames, and the filmstrip's width grows with --frames:
    100000 asked for 48 GiB). Sets a.frames where it was not given. Raises Refused."""
    T = task.horizon
    if a.every >= T:
        raise Refused(f"argument --every: {a.every} must be <= {T - 1} ({task.name} has {T} records, 0 .. {T - 1}: "
                      "a larger step draws record 0 alone)")
    have = frames_per_row(T, a.every)
    if a.frames is None:
        a.frames = min(FRAMES, have)
    elif a.frames > have:
        raise Refused(f"argument --frames: {a.frames} must be <= {have} (the frames a row has: records 0, {a.every}, "
                      f"{2 * a.every}, ... of {task.name}'s {T})")


def check_samples(a, task) -> None:
    """--samples at most the sampled arms the renderer's scene holds (sample_room: beyond it
    arms would be dropped). Needs mujoco imported, so after gl.choose(). Raises Refused."""
    room = sample_room(task)
    if a.samples > room:
        raise Refused(f"argument --samples: {a.samples} must be <= {room} (the sampled arms that fit, with the mean, the "
                      f"targets and the path, in the renderer's scene of {MAX_GEOM} geoms for {task.name})")


@one_line_refusals
def main(argv=None) -> int:
    p = Parser(description=__doc__.splitlines()[0])
    p.add_argument("run", type=in_path, help="a run folder <out>/<task>/<label>/seed<k> with a checkpoint")
    p.add_argument("--samples", type=sample_count, default=4,
                   help="sampled trajectories drawn besides the mean (at most what the renderer's scene holds)")
    p.add_argument("--frames", type=positive, default=None,
                   help=f"stills per row of the filmstrip (default {FRAMES}; at most the frames a row has)")
    p.add_argument("--every", type=positive, default=2, help="render every n-th record (below the task's records)")
    p.add_argument("--size", type=int, nargs=2, default=(360, 480), metavar=("H", "W"), help="frame size in pixels")
    p.add_argument("--iterations", type=positive, default=None, metavar="N",
                   help="draw the distribution every N iterations (re-running the search), not only start and end")
    p.add_argument("--mp4", action="store_true", help="also write <stem>.mp4 (needs imageio-ffmpeg: pip install -e '.[video]')")
    p.add_argument("--out", type=out_path, default=None, help="folder of render.gif / render.png (default: the run folder)")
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
        if a.out:
            check_folder_out(a.out)  # before the work: a bad --out is said at once
        else:
            refuse_packed_default(a.run)
        run = open_run(a.run)  # imports no mujoco: its GL backend is still open
        check_steps(a, run.task)
        gl.choose()  # before mujoco is imported (MuJoCo reads MUJOCO_GL then)
        require_physics(run, a.run)
        check_samples(a, run.task)
    except gl.NoGL as e:
        raise Refused(str(e), NO_GL) from None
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
    try:
        rows = [render_frames(task.at_iteration(i), trajectories(task, promps[i], a.samples), a.every, tuple(a.size))
                for i in wanted]
    except gl.NoGL as e:  # the backend chosen opened no context in this process after all
        raise Refused(str(e), NO_GL) from None
    out = pathlib.Path(a.out) if a.out else folder
    stem = run_name(run).replace("/", "-") if a.out else "render"  # <task>-<label>-seed<k>: one name per run
    frames = [f for row in rows for f in row]
    interrupts.check()  # a signal recorded during a lazy import: stop before writing anything
    try:
        out.mkdir(parents=True, exist_ok=True)
        write_outputs(out, stem, frames, filmstrip(rows, a.frames), ms=int(1000 * task.control_dt * a.every),
                      mp4_fps=1.0 / (task.control_dt * a.every) if a.mp4 else None)
    except OSError as e:
        raise Refused(f"cannot write into {out}: {e.strerror or e}", CANNOT_WRITE) from None
    kinds = ".gif, .mp4 and .png" if a.mp4 else ".gif and .png"
    print(f"{out / stem}{kinds}: {task.name}, rows after {', '.join(map(str, wanted))} iterations (top to bottom)")
    return 0

