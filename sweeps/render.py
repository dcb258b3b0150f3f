"""See the motion: a GIF and a filmstrip PNG of a run's search distribution, at the start of the
search and at its end (the run's checkpoint), with the targets drawn.

    python sweeps/render.py runs/viapoint/mi_em/seed0              # -> <run>/render.gif, render.png
    python sweeps/render.py runs/reach7/mi_em/seed0 --samples 6 --out results/render

Each frame draws the mean trajectory's arm (opaque) and `--samples` sampled ones (translucent),
simulated with the search's own MJX rollout, the targets as red spheres and the mean's end-effector
path so far. The GIF shows the start distribution, then the final one; the filmstrip has both
as rows of `--frames` stills. Rendering is MuJoCo's offscreen `mujoco.Renderer`: set MUJOCO_GL to
egl on a GPU machine; without a display this script defaults it to osmesa (Debian: libosmesa6).
"""
from __future__ import annotations

import argparse
import os
import pathlib
import sys

import numpy as np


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


def save_gif(frames: list[np.ndarray], path: pathlib.Path, ms: int) -> None:
    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=ms, loop=0)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", help="a run folder <out>/<task>/<label>/seed<k> with a checkpoint")
    p.add_argument("--samples", type=int, default=4, help="sampled trajectories drawn besides the mean")
    p.add_argument("--frames", type=int, default=6, help="stills per row of the filmstrip")
    p.add_argument("--every", type=int, default=2, help="render every n-th record")
    p.add_argument("--size", type=int, nargs=2, default=(360, 480), metavar=("H", "W"), help="frame size in pixels")
    p.add_argument("--out", default=None, help="folder of render.gif / render.png (default: the run folder)")
    a = p.parse_args(argv)
    folder = pathlib.Path(a.run)
    if a.samples < 0 or a.frames < 1 or a.every < 1 or min(a.size) < 16:
        print(f"error: need --samples >= 0, --frames >= 1, --every >= 1, --size >= 16 16 "
              f"(got {a.samples}, {a.frames}, {a.every}, {a.size})", file=sys.stderr)
        return 2
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        os.environ["MUJOCO_GL"] = "osmesa"
    from mjx_mips.experiment.results import load_run
    from mjx_mips.experiment.store import RunError
    from mjx_mips.validation import ConfigError

    try:
        run = load_run(folder)
    except (RunError, ConfigError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    task, final, iteration = run.task, run.promp, run.iteration
    if not task.physics:
        print(f"error: task {task.name!r} has no physics model to render", file=sys.stderr)
        return 2
    rows = [render_frames(task, trajectories(task, promp, a.samples), a.every, tuple(a.size)) for promp in (task.init_promp(), final)]
    out = pathlib.Path(a.out) if a.out else folder
    out.mkdir(parents=True, exist_ok=True)
    stem = f"{task.name}-{folder.parent.name}" if a.out else "render"
    save_gif(rows[0] + rows[1], out / f"{stem}.gif", ms=int(1000 * task.control_dt * a.every))
    from PIL import Image

    Image.fromarray(filmstrip(rows, a.frames)).save(out / f"{stem}.png")
    print(f"{out / stem}.gif and .png: {task.name}, start (top) and after {iteration} iterations (bottom)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
