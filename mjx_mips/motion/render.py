"""A run's search distribution as pictures (`python sweeps/render.py`): the distribution at chosen
iterations (`rerun` re-runs the search to them), sample paths simulated in MJX (`trajectories`),
MuJoCo's offscreen renderer over them (`render_frames`, `camera_for`), and the GIF, filmstrip PNG
and mp4 (`write_outputs`). Call `mjx_mips.gl.choose()` before anything imports mujoco (the
command does): MuJoCo reads MUJOCO_GL, the OpenGL backend, when it is imported.
"""
from __future__ import annotations

import io
import os
import pathlib

import numpy as np

MAX_SIZE = 4096  # pixels per side: MuJoCo's offscreen buffer is sized to the frame, up to what GL drivers commonly allow
MAX_GEOM = 10000  # the renderer's scene holds this many geoms (mujoco.Renderer's default): every arm of a frame goes in it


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
    """H.264 mp4 (yuv420p, which players expect; crf 10) of frames [H, W, 3] uint8, piped to the
    ffmpeg binary imageio-ffmpeg carries; odd sizes are padded by one row / column of the edge
    pixels (yuv420p needs even ones). Raises OSError (ffmpeg's last line).

    The container is named (-f mp4), not left to ffmpeg's guess from the suffix: write_outputs
    writes into .<stem>.mp4.tmp<pid> (the name remove_stale_temporaries cleans), whose suffix
    names no format. ffmpeg is started here, not by imageio_ffmpeg.write_frames: that one puts it
    in a process group of its own (so that Ctrl-C at the terminal reaches this process, which
    then stops ffmpeg) with preexec_fn=os.setpgrp, Python code run in the forked child before
    exec, which is what JAX's fork RuntimeWarning is about (such a child of a multithreaded
    process can deadlock); process_group=0 does the same setpgid in C between fork and exec,
    no Python in the child, and so no warning."""
    import subprocess
    import tempfile

    import imageio_ffmpeg

    h, w = frames[0].shape[:2]
    H, W = h + h % 2, w + w % 2
    cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-v", "error", "-f", "rawvideo", "-vcodec", "rawvideo", "-s", f"{W}x{H}",
           "-pix_fmt", "rgb24", "-r", f"{fps:.6g}", "-i", "-", "-an", "-vcodec", "libx264", "-pix_fmt", "yuv420p", "-crf", "10",
           "-f", "mp4", str(path)]
    with tempfile.TemporaryFile() as log:
        proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=log, bufsize=0, process_group=0)
        try:
            try:
                for f in frames:
                    proc.stdin.write(np.ascontiguousarray(np.pad(f, ((0, H - h), (0, W - w), (0, 0)), mode="edge")).tobytes())
            except BrokenPipeError:
                pass  # ffmpeg stopped: its status and last line say why
            finally:
                proc.stdin.close()
            status = proc.wait()
        finally:
            if proc.poll() is None:  # interrupted while writing: ffmpeg is not left behind
                proc.kill()
                proc.wait()
        if status != 0:
            log.seek(0)
            lines = log.read().decode(errors="replace").strip().splitlines()
            raise OSError(f"ffmpeg exit status {status}: {lines[-1].strip() if lines else 'no message'}")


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


def frames_per_row(records: int, every: int) -> int:
    """How many frames render_frames makes of `records` records: records 0, every, 2 every, ..."""
    return len(range(0, records, every))


def sample_room(task) -> int:
    """The most sampled arms render_frames can draw besides the mean in a scene of MAX_GEOM geoms,
    with the floor, the targets and a path mark per record: counted by building the scene as
    render_frames does (mjv_updateScene and mjv_addGeoms need no OpenGL context)."""
    import mujoco

    m = task.load_model()
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    scn, opt, pert, cam = mujoco.MjvScene(m, maxgeom=MAX_GEOM), mujoco.MjvOption(), mujoco.MjvPerturb(), mujoco.MjvCamera()
    mujoco.mjv_updateScene(m, d, opt, pert, cam, mujoco.mjtCatBit.mjCAT_ALL, scn)
    base = scn.ngeom
    mujoco.mjv_addGeoms(m, d, opt, pert, mujoco.mjtCatBit.mjCAT_DYNAMIC, scn)
    arm = max(scn.ngeom - base, 1)
    return max((MAX_GEOM - base - 1 - len(task.targets) - task.horizon) // arm, 0)


def render_frames(task, qs: np.ndarray, every: int = 2, size=(360, 480)) -> list[np.ndarray]:
    """Frames [H, W, 3] uint8: record 0, every, 2 every, ... of trajectories qs [1 + n, T, nq]
    (n <= sample_room(task): every arm is drawn). Raises mjx_mips.gl.NoGL when MuJoCo cannot make
    its OpenGL context (mujoco.FatalError), as one line."""
    import mujoco

    m = task.load_model()
    m.vis.global_.offheight, m.vis.global_.offwidth = max(m.vis.global_.offheight, size[0]), max(m.vis.global_.offwidth, size[1])
    m.vis.headlight.ambient[:] = 0.45
    m.vis.headlight.diffuse[:] = 0.55
    data = [mujoco.MjData(m) for _ in qs]
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, task.ee_site)
    opt, pert, cam = mujoco.MjvOption(), mujoco.MjvPerturb(), camera_for(task)
    try:
        renderer = mujoco.Renderer(m, *size, max_geom=MAX_GEOM)
    except mujoco.FatalError as e:  # the backend mjx_mips.gl.choose() found opens no context after all
        from mjx_mips import gl

        raise gl.NoGL(f"MUJOCO_GL={os.environ.get('MUJOCO_GL', '')}: {str(e).splitlines()[0]}; {gl.INSTALL}") from None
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
            if scn.ngeom < scn.maxgeom:  # sample_room leaves room for it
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
    from mjx_mips.experiment.store import atomic_write, check_replaceable, remove_stale_temporaries

    for kind in ("gif", "png", "mp4"):  # first, so that a failure below still leaves none behind
        check_replaceable(out / f"{stem}.{kind}")  # a pipe or device there is never renamed over (the mp4 by os.replace)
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
