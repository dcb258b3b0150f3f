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

from mjx_mips.experiment import interrupts  # the standard library only


import io
import os
import pathlib
import sys

import numpy as np

from mjx_mips import gl
from mjx_mips.commands.common import (CANNOT_WRITE, Parser, Refused, fail, non_negative, open_run, positive, require_physics,
                                      run_name)

MAX_SIZE = 4096  # pixels per side: MuJoCo's offscreen buffer is sized to the frame, up to what GL drivers commonly allow
NO_GL = 7  # exit status: no OpenGL backend works here (the line names what to install)


def rerun(run, iterations: list[int]):
    """The search distributions after each of `iterations` (each <= run.iteration) iterations,
    made by re-running the run's search from its settings. A run made as one of n_seeds = S seeds
    vmapped together (its summary's n_seeds_together) is re-run the same way, with seeds
    seed .. seed + S - 1 as one program, its own in the first slot (a one-seed program rounds
    differently, and the search amplifies that: the committed viapoint run re-run alone ended
    0.47 away in mu_w). -> ({i: ProMP (host arrays)}, max |mu_w - checkpoint's mu_w| at
    run.iteration or None if not re-run that far, whether the re-run's mean-trajectory rewards
    equal metrics.jsonl's)."""
    import jax

    from mjx_mips.experiment.train import search_of, seed_keys_of, steps

    exp, task = run.experiment, run.task
    S = int((run.summary or {}).get("n_seeds_together", 1))
    search = search_of(exp, task, n_seeds=S, shard=False)
    keys = seed_keys_of(exp, S)
    mine = (lambda tree: tree) if S == 1 else (lambda tree: jax.tree.map(lambda x: x[0], tree))
    state, wanted, out, rewards = search.init(), set(iterations), {}, []
    if 0 in wanted:
        out[0] = mine(jax.device_get(state.promp))
    for step in steps(search, state, keys, 0, max(wanted)):
        rewards.append(float(mine(jax.device_get(step.metrics["mean_traj_reward"]))))
        if step.iteration + 1 in wanted:
            out[step.iteration + 1] = mine(jax.device_get(step.state.promp))
    diff = None
    if run.iteration in out:
        diff = float(np.max(np.abs(np.asarray(out[run.iteration].mu_w) - np.asarray(run.promp.mu_w))))
    logged = list(run.metrics.get("mean_traj_reward", []))[: len(rewards)]
    return out, diff, len(logged) == len(rewards) and logged == rewards


def save_mp4(frames: list[np.ndarray], path: pathlib.Path, fps: float) -> None:
    """H.264 mp4 (yuv420p, which players expect) of frames [H, W, 3] uint8 through imageio-ffmpeg;
    odd sizes are padded by one row / column of the edge pixels (yuv420p needs even ones)."""
    import imageio_ffmpeg

    h, w = frames[0].shape[:2]
    H, W = h + h % 2, w + w % 2
    writer = imageio_ffmpeg.write_frames(str(path), (W, H), fps=fps, codec="libx264", pix_fmt_in="rgb24",
                                         pix_fmt_out="yuv420p", macro_block_size=2, quality=8)
    writer.send(None)
    try:
        for f in frames:
            writer.send(np.ascontiguousarray(np.pad(f, ((0, H - h), (0, W - w), (0, 0)), mode="edge")))
    finally:
        writer.close()


def trajectories(task, promp, n_samples: int, seed: int = 0) -> np.ndarray:
    """qpos of the mean trajectory and n sampled ones, simulated by the MJX rollout. -> [1 + n, T, nq]."""
    import jax

    from mjx_mips.promp import sample_weights
    from mjx_mips.rollout import make_rollout

    W = promp.mu_w[None]
    if n_samples:
        W = jax.numpy.concatenate([W, sample_weights(promp, jax.random.PRNGKey(seed), n_samples)])
    return np.asarray(make_rollout(task)(W).q)


def camera_for(task):
    """A free camera: top-down for a planar arm (all targets at z = 0), oblique otherwise."""
    import mujoco

    cam = mujoco.MjvCamera()
    pts = np.array([tg.point for tg in task.targets])
    cam.lookat[:] = [0.4, 0.35, 0.0] if np.allclose(pts[:, 2], 0) else [0.3, 0.0, 0.35]
    if np.allclose(pts[:, 2], 0):
        cam.distance, cam.elevation, cam.azimuth = 1.45, -90.0, 90.0
    else:
        cam.distance, cam.elevation, cam.azimuth = 1.5, -25.0, 135.0
    return cam


def render_frames(task, qs: np.ndarray, every: int = 2, size=(360, 480)) -> list[np.ndarray]:
    """Frames [H, W, 3] uint8: record 0, every, 2 every, ... of trajectories qs [1 + n, T, nq]."""
    import mujoco

    m = task.load_model()
    m.vis.global_.offheight, m.vis.global_.offwidth = max(m.vis.global_.offheight, size[0]), max(m.vis.global_.offwidth, size[1])
    m.vis.headlight.ambient[:] = 0.45
    m.vis.headlight.diffuse[:] = 0.55
    data = [mujoco.MjData(m) for _ in qs]
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, task.ee_site)
    opt, pert, cam = mujoco.MjvOption(), mujoco.MjvPerturb(), camera_for(task)
    renderer = mujoco.Renderer(m, *size)
    frames, path = [], []
    try:
        for t in range(0, qs.shape[1], every):
            for d, q in zip(data, qs):
                d.qpos[:] = q[t]
                mujoco.mj_kinematics(m, d)
            path.append(data[0].site_xpos[site].copy())
            renderer.update_scene(data[0], camera=cam)
            scn = renderer.scene
            for d in data[1:]:  # the sampled arms, translucent
                start = scn.ngeom
                mujoco.mjv_addGeoms(m, d, opt, pert, mujoco.mjtCatBit.mjCAT_DYNAMIC, scn)
                for g in range(start, scn.ngeom):
                    scn.geoms[g].rgba[3] = 0.25
            floor = np.array([1.5, 1.5, 0.01])  # a light ground below the arm: MJCFs here have none
            mujoco.mjv_initGeom(scn.geoms[scn.ngeom], mujoco.mjtGeom.mjGEOM_BOX, floor, np.array([0.3, 0.2, -0.06]),
                                np.eye(3).ravel(), np.array([0.92, 0.92, 0.9, 1.0], np.float32))
            scn.ngeom += 1
            marks = [(tg.point, 0.025, (0.9, 0.1, 0.1, 1.0)) for tg in task.targets]
            marks += [(p, 0.006, (0.1, 0.3, 0.9, 0.8)) for p in path]  # the mean's end-effector path
            for pos, radius, rgba in marks:
                if scn.ngeom >= scn.maxgeom:
                    break
                mujoco.mjv_initGeom(scn.geoms[scn.ngeom], mujoco.mjtGeom.mjGEOM_SPHERE, np.array([radius, 0, 0]),
                                    np.asarray(pos, np.float64), np.eye(3).ravel(), np.asarray(rgba, np.float32))
                scn.ngeom += 1
            frames.append(renderer.render().copy())
    finally:
        renderer.close()
    return frames


def filmstrip(rows: list[list[np.ndarray]], n: int) -> np.ndarray:
    """n evenly spaced frames of each row, side by side, rows stacked. -> [H * rows, W * n, 3]."""
    picked = [[r[i] for i in np.linspace(0, len(r) - 1, n).round().astype(int)] for r in rows]
    return np.concatenate([np.concatenate(p, axis=1) for p in picked], axis=0)


def gif_bytes(frames: list[np.ndarray], ms: int) -> bytes:
    """An endless GIF of frames [H, W, 3] uint8, ms per frame."""
    from PIL import Image

    buf = io.BytesIO()
    images = [Image.fromarray(f) for f in frames]
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:], duration=ms, loop=0)
    return buf.getvalue()


def png_bytes(image: np.ndarray) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="PNG")
    return buf.getvalue()


def write_outputs(out: pathlib.Path, stem: str, frames, strip: np.ndarray, ms: int, mp4_fps: float | None) -> None:
    """<stem>.gif, <stem>.png and (mp4_fps given) <stem>.mp4 in out, each renamed into place whole
    once all are made: a failure or a kill leaves the previous outputs, never a partial one, and
    the temporary files of a killed earlier call are removed first. Raises OSError."""
    from mjx_mips.experiment.store import atomic_write, remove_stale_temporaries

    for kind in ("gif", "png", "mp4"):  # first, so that a failure below still leaves none behind
        remove_stale_temporaries(out / f"{stem}.{kind}")  # the mp4's temporary is named as atomic_write's
    gif, png = gif_bytes(frames, ms), png_bytes(strip)
    video = out / f".{stem}.mp4.tmp{os.getpid()}"
    try:
        if mp4_fps is not None:
            save_mp4(frames, video, mp4_fps)
            with open(video, "rb") as f:
                os.fsync(f.fileno())
        atomic_write(out / f"{stem}.gif", gif)
        atomic_write(out / f"{stem}.png", png)
        if mp4_fps is not None:
            os.replace(video, out / f"{stem}.mp4")
    finally:
        video.unlink(missing_ok=True)


def checkpoints(last: int, step: int | None) -> list[int]:
    """The iterations to draw: 0 and the last one, or 0, step, 2 step, ... and the last one."""
    return [0, last] if step is None else sorted(set(range(0, last, step)) | {last})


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

