"""sweeps/render.py: the filmstrip layout, the camera choice, bad input, the choice of the OpenGL
backend, whole outputs, and (where a GL backend exists, as Mesa's EGL on a stock Debian image) one
real frame against a stored picture."""
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from _cli import skip_only_without_gl
from mjx_mips.commands import render as render_command
from mjx_mips.motion import render
from mjx_mips.tasks import get_task


def test_filmstrip_picks_evenly_spaced_frames_per_row():
    rows = [[np.full((2, 3, 3), i, np.uint8) for i in range(10)], [np.full((2, 3, 3), 100 + i, np.uint8) for i in range(7)]]
    strip = render.filmstrip(rows, 4)
    assert strip.shape == (4, 12, 3)
    np.testing.assert_array_equal(strip[0, ::3, 0], [0, 3, 6, 9])  # first, last and two between
    np.testing.assert_array_equal(strip[2, ::3, 0], [100, 102, 104, 106])


def test_camera_is_top_down_for_planar_tasks_and_oblique_in_3d():
    assert render.camera_for(get_task("viapoint")).elevation == -90.0
    assert render.camera_for(get_task("reach7")).elevation > -90.0


def test_bad_input_is_one_line(tmp_path, capsys):
    assert render_command.main([str(tmp_path)]) == 2
    assert capsys.readouterr().err.strip() == f"error: {tmp_path} is not a run folder (no config.yaml)"


def test_mp4_holds_the_frames_written(tmp_path):
    """save_mp4 (imageio-ffmpeg, H.264 yuv420p), read back: frame count, size (odd sizes padded to
    even) and colours within the codec's loss."""
    import imageio_ffmpeg  # the dev extra installs it (as the video extra does): its absence is a failure
    colours = [(200, 30, 30), (30, 200, 30), (30, 30, 200)] * 4
    frames = [np.tile(np.array(c, np.uint8), (37, 50, 1)) for c in colours]  # 37 rows: odd
    path = tmp_path / "clip.mp4"
    render.save_mp4(frames, path, fps=12.5)
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    assert tuple(meta["size"]) == (50, 38) and meta["fps"] == pytest.approx(12.5)
    back = [np.frombuffer(f, np.uint8).reshape(38, 50, 3) for f in reader]
    assert len(back) == len(frames)
    for got, c in zip(back, colours):
        assert np.abs(got[:37].astype(int).mean((0, 1)) - c).max() < 12  # flat colours survive H.264 closely


def test_iterations_to_draw():
    assert render.checkpoints(40, None) == [0, 40]
    assert render.checkpoints(40, 10) == [0, 10, 20, 30, 40]
    assert render.checkpoints(25, 10) == [0, 10, 20, 25]


def test_rerun_retraces_the_run(tmp_path):
    """The distributions before the checkpoint come from re-running the search: on the same
    machine and program (one seed) they end bitwise on the checkpoint, with the logged rewards."""
    from mjx_mips.experiment import cli
    from mjx_mips.experiment.results import load_run

    out = tmp_path / "runs"
    assert cli.main(["task=synthetic", "batch=16", "iterations=3", "progress=false", f"out={out}"]) == 0
    run = load_run(out / "synthetic" / "mi_em" / "seed0")
    promps, diff, same = render.rerun(run, [0, 2, 3])
    assert sorted(promps) == [0, 2, 3] and diff == 0.0 and same
    np.testing.assert_array_equal(promps[0].mu_w, run.initial_promp.mu_w)


def test_bad_options_are_one_line(tmp_path, capsys):
    for argv, message in [
        ([str(tmp_path), "--samples", "-2"], "error: argument --samples: -2 must be >= 0"),
        ([str(tmp_path), "--iterations", "0"], "error: argument --iterations: 0 must be >= 1"),
        ([str(tmp_path), "--size", "8", "300"], "error: argument --size: need H and W >= 16 (got 8 300)"),
    ]:
        assert render_command.main(argv) == 2
        err = capsys.readouterr().err
        assert err.strip() == message, err


@pytest.mark.slow  # the fast tier: test_rerun_retraces_the_run
def test_rerun_of_a_seed_run_with_others_vmapped(tmp_path):
    """A run made with n_seeds = 2 is re-run as 2 seeds in one program: bitwise again."""
    from mjx_mips.experiment import cli
    from mjx_mips.experiment.results import load_run

    out = tmp_path / "runs"
    assert cli.main(["task=synthetic", "batch=16", "iterations=3", "n_seeds=2", "progress=false", f"out={out}"]) == 0
    run = load_run(out / "synthetic" / "mi_em" / "seed0")
    assert run.summary["n_seeds_together"] == 2
    _, diff, same = render.rerun(run, [3])
    assert diff == 0.0 and same


HERE = pathlib.Path(__file__).resolve().parent


def test_the_gl_backend_is_the_first_that_opens_a_context():
    from mjx_mips import gl

    tried = []

    def fake(works):
        def try_backend(b):
            tried.append(b)
            return None if b in works else f"{b} is missing"
        return try_backend

    env = {}  # no display, no MUJOCO_GL: EGL first (a stock Debian image has it), then OSMesa
    if "mujoco" in sys.modules:  # the choice is fixed once mujoco is imported: test the order alone
        assert gl.candidates(env) == ("egl", "osmesa")
        assert gl.candidates({"DISPLAY": ":0"}) == ("glfw", "egl", "osmesa")
        assert gl.candidates({"MUJOCO_GL": "OSMesa "}) == ("osmesa",)
        return
    assert gl.choose(env, fake({"osmesa"})) == "osmesa" and env["MUJOCO_GL"] == "osmesa" and tried == ["egl", "osmesa"]


def test_no_gl_backend_is_one_line_naming_each_failure_and_what_to_install(monkeypatch):
    from mjx_mips import gl

    monkeypatch.delitem(sys.modules, "mujoco", raising=False)  # choose() tries only before mujoco is imported
    with pytest.raises(gl.NoGL) as e:
        gl.choose({}, lambda b: f"lib{b} not found")
    text = str(e.value)
    assert "\n" not in text and "egl: libegl not found; osmesa: libosmesa not found" in text and "apt install libegl1" in text
    with pytest.raises(gl.NoGL, match=r"\(osmesa: no\)"):  # a backend the user set is the only one tried
        gl.choose({"MUJOCO_GL": "osmesa"}, lambda b: "no")


def test_outputs_are_renamed_into_place_whole(tmp_path, monkeypatch):
    """A failure while making the mp4 leaves the previous GIF and PNG as they were; leftovers of a
    killed earlier call are removed; a success replaces all three."""
    frames = [np.full((8, 10, 3), c, np.uint8) for c in (0, 120, 240)]
    render.write_outputs(tmp_path, "a", frames, frames[0], ms=40, mp4_fps=None)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert sorted(before) == ["a.gif", "a.png"]
    import subprocess

    gone = int(subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True).stdout)
    (tmp_path / f".a.gif.tmp{gone}").write_bytes(b"left by a kill")  # a pid no longer alive
    (tmp_path / f".a.mp4.tmp{gone}").write_bytes(b"left by a kill")

    def broken(frames, path, fps):
        path.write_bytes(b"half an mp4")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(render, "save_mp4", broken)
    with pytest.raises(OSError):
        render.write_outputs(tmp_path, "a", frames[::-1], frames[2], ms=40, mp4_fps=25.0)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before  # nothing half-made, leftovers gone
    from PIL import Image

    render.write_outputs(tmp_path, "a", frames[::-1], frames[2], ms=40, mp4_fps=None)
    assert np.asarray(Image.open(tmp_path / "a.png"))[0, 0, 0] == 240


def test_a_pipe_where_an_output_goes_is_never_renamed_over(tmp_path, monkeypatch):
    """<stem>.mp4 is renamed into place by os.replace, not atomic_write: a named pipe there is
    refused as atomic_write refuses one (OSError), before any output is written, and stays a pipe."""
    import os
    import stat

    frames = [np.full((8, 10, 3), c, np.uint8) for c in (0, 120, 240)]
    os.mkfifo(tmp_path / "a.mp4")
    monkeypatch.setattr(render, "save_mp4", lambda frames, path, fps: path.write_bytes(b"an mp4"))
    with pytest.raises(OSError, match="is not a regular file"):
        render.write_outputs(tmp_path, "a", frames, frames[0], ms=40, mp4_fps=25.0)
    assert stat.S_ISFIFO(os.lstat(tmp_path / "a.mp4").st_mode) and sorted(p.name for p in tmp_path.iterdir()) == ["a.mp4"]


def test_a_size_beyond_the_limit_is_one_line(tmp_path, capsys):
    assert render_command.main([str(tmp_path), "--size", "5000", "100"]) == 2
    assert capsys.readouterr().err.strip() == f"error: argument --size: need H and W <= {render.MAX_SIZE} (got 5000 100)"


@pytest.mark.slow  # a process of its own (MuJoCo reads MUJOCO_GL when imported)
def test_a_frame_really_renders_and_matches_the_stored_picture(tmp_path):
    """tests/_render_frame.py renders viapoint's arm at fixed joint angles (no multisampling, no
    shadows) on the backend mjx_mips.gl chooses; skipped where none works. The bound: OpenGL leaves
    a pixel open only where its centre lies on an edge (the coverage rule's ties; an edge moved
    by rounding moves one pixel) and to the rounding of 8-bit colour (1 level per operation: 3
    allowed); so every pixel of the stored picture farther than one pixel from an edge (its 3 x 3
    neighbourhood within 8 levels) must match within 3 levels. 144 of the arm's pixels are such,
    so a missing or moved arm fails."""
    out = tmp_path / "frame.npy"
    r = subprocess.run([sys.executable, str(HERE / "_render_frame.py"), str(out)], cwd=tmp_path,
                       capture_output=True, text=True, timeout=600)
    if r.returncode == 77:
        skip_only_without_gl(r.stderr.strip())
    assert r.returncode == 0, r.stderr
    from PIL import Image

    got = np.load(out).astype(int)
    want = np.asarray(Image.open(HERE / "data" / "render-viapoint.png")).astype(int)
    assert got.shape == want.shape
    H, W = want.shape[:2]
    pad = np.pad(want, ((1, 1), (1, 1), (0, 0)), mode="edge")
    windows = np.stack([pad[i:i + H, j:j + W] for i in range(3) for j in range(3)])
    flat = (windows.max(0) - windows.min(0)).max(-1) <= 8
    arm = want.mean(-1) < 160
    assert (arm & flat).sum() > 100  # the comparison covers the arm itself, not only the background
    worst = np.abs(got - want).max(-1)[flat]
    assert worst.max() <= 3, f"{(worst > 3).sum()} pixels away from edges differ by up to {worst.max()} levels"


# ---- bounds the run's task sets, the mp4 through its temporary, a display that cannot be opened ----
class _Began(Exception):
    """Raised by a stand-in for the work: the command got past its checks."""


def _no_work(*args, **kwargs):
    raise _Began


def test_every_frames_and_samples_beyond_the_task_are_one_line_before_any_work(tmp_path, capsys, monkeypatch):
    """--every 100000 ended in a GIF OverflowError, --frames 100000 in a 48 GiB allocation,
    --samples 100000000 in an XLA abort: each is refused in one line, status 2, before anything
    is simulated or rendered."""
    from mjx_mips import gl
    from _builders import fabricate_run

    run = str(fabricate_run(tmp_path / "runs", "viapoint"))
    for name in ("trajectories", "render_frames", "rerun"):
        monkeypatch.setattr(render_command, name, _no_work)
    monkeypatch.setattr(gl, "choose", lambda *args, **kwargs: "egl")  # no backend is needed to check options
    cases = [
        (["--every", "100000"], "error: argument --every: 100000 must be <= 99 (viapoint has 100 records, 0 .. 99"),
        (["--every", "100"], "error: argument --every: 100 must be <= 99"),
        (["--frames", "100000"], "error: argument --frames: 100000 must be <= 50 (the frames a row has"),
        (["--every", "40", "--frames", "4"], "error: argument --frames: 4 must be <= 3"),  # records 0, 40, 80
        (["--samples", "100000000"], "error: argument --samples: 100000000 must be <= 65535"),
    ]
    for k in range(len(cases) + 1):
        if k == len(cases):  # last: the bound of the scene
            room = render.sample_room(get_task("viapoint"))
            assert 100 < room < 10000 // 6  # the planar arm's 6 geoms an arm, in a scene of 10000
            cases.append((["--samples", str(room + 1)],
                          f"error: argument --samples: {room + 1} must be <= {room} (the sampled arms that fit"))
        argv, message = cases[k]
        assert render_command.main([run, *argv, "--out", str(tmp_path / "out")]) == 2, argv
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and err.startswith(message), (argv, err)
    assert not list((tmp_path / "out").iterdir())
    for argv in (["--every", "99", "--frames", "2"], ["--samples", str(room)]):  # the bounds themselves are taken
        with pytest.raises(_Began):
            render_command.main([run, *argv, "--out", str(tmp_path / "out")])
    from types import SimpleNamespace

    a = SimpleNamespace(every=50, frames=None)  # the default --frames 6 shrinks to the 2 frames there are
    render_command.check_steps(a, get_task("viapoint"))
    assert a.frames == 2


def test_the_mp4_is_written_whole_through_its_temporary_without_a_fork_warning(tmp_path):
    """write_outputs makes the mp4 in .<stem>.mp4.tmp<pid> (the name remove_stale_temporaries
    cleans after a kill) and renames it; that name has no .mp4 ending, so ffmpeg must be told the
    format (it failed: 'Error opening output files: Invalid argument', status 6). Neither older
    test wrote through it: test_mp4_holds_the_frames_written gives save_mp4 a name ending in .mp4,
    test_outputs_are_renamed_into_place_whole replaces save_mp4. And with JAX up (its at-fork hook
    warns when a fork runs Python in the child, as imageio-ffmpeg's preexec_fn=os.setpgrp did)
    no RuntimeWarning."""
    import warnings

    import imageio_ffmpeg
    import jax

    jax.numpy.zeros(1).block_until_ready()  # JAX's backend up: its at-fork warning installed
    frames = [np.full((36, 50, 3), c, np.uint8) for c in (0, 120, 240)] * 2
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        render.write_outputs(tmp_path, "a", frames, frames[0], ms=40, mp4_fps=25.0)
    assert not [w for w in caught if "fork" in str(w.message)], [str(w.message) for w in caught]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.gif", "a.mp4", "a.png"]  # no temporary left
    with warnings.catch_warnings():  # imageio-ffmpeg's reader forks with preexec_fn: its warning, not the command's
        warnings.filterwarnings("ignore", "os.fork", RuntimeWarning)
        reader = imageio_ffmpeg.read_frames(str(tmp_path / "a.mp4"))
        meta = next(reader)
        back = [np.frombuffer(f, np.uint8).reshape(36, 50, 3) for f in reader]
    assert tuple(meta["size"]) == (50, 36) and meta["fps"] == pytest.approx(25.0)
    assert len(back) == len(frames)
    for got, want in zip(back, frames):
        assert abs(got.astype(int).mean() - int(want[0, 0, 0])) < 12  # flat greys survive H.264 closely


def test_a_failing_ffmpeg_is_an_oserror_of_one_line(tmp_path):
    """ffmpeg's own failure (here: a folder that does not exist) comes back as one OSError line,
    which the command prints with status 6."""
    frames = [np.zeros((16, 16, 3), np.uint8)]
    with pytest.raises(OSError) as e:
        render.save_mp4(frames, tmp_path / "missing" / "clip.mp4", fps=10.0)
    assert "ffmpeg exit status" in str(e.value) and "\n" not in str(e.value)


def test_the_probe_fails_glfw_on_a_display_that_cannot_be_opened(monkeypatch):
    """With DISPLAY=:77 (no X server) glfw fails with warnings only and mujoco.GLContext 'succeeds'
    without a context: the probe must see the failure (it renders a frame, GLFW's errors raised)."""
    from mjx_mips import gl

    monkeypatch.setenv("DISPLAY", ":77")
    why = gl.probe("glfw")
    assert why is not None and "\n" not in why


def test_a_display_that_cannot_be_opened_falls_back_to_another_backend(tmp_path, monkeypatch):
    """A child with DISPLAY=:77 and no MUJOCO_GL renders a frame (on EGL where Mesa's is, as on CI;
    else OSMesa) and prints no GLFW warning; it rendered nothing before (glfw chosen, then a
    mujoco.FatalError traceback). Skipped only where there is no GL at all."""
    import os

    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    env["DISPLAY"] = ":77"
    out = tmp_path / "frame.npy"
    r = subprocess.run([sys.executable, str(HERE / "_render_frame.py"), str(out)], cwd=tmp_path, env=env,
                       capture_output=True, text=True, timeout=600)
    if r.returncode == 77:
        assert "glfw: " in r.stderr and "\n" not in r.stderr.strip(), r.stderr  # the display's backend was tried
        monkeypatch.delenv("DISPLAY", raising=False)  # the child's display was a fake one: only GL libraries count
        skip_only_without_gl(r.stderr.strip())
    assert r.returncode == 0, r.stderr
    assert "GLFW" not in r.stderr, r.stderr
    frame = np.load(out)
    assert frame.shape == (192, 256, 3) and frame.std() > 0


def test_no_working_backend_with_a_bad_display_is_status_7_and_one_line(tmp_path):
    """MUJOCO_GL=glfw (only that one is tried) and DISPLAY=:77: exit status 7, one line naming
    GLFW's failure and what to install; it was status 1, GLFW warnings and a traceback."""
    import os

    from _builders import fabricate_run

    run = fabricate_run(tmp_path / "runs", "viapoint")
    env = dict(os.environ, DISPLAY=":77", MUJOCO_GL="glfw")
    r = subprocess.run([sys.executable, str(HERE.parent / "sweeps" / "render.py"), str(run), "--out", str(tmp_path / "out")],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 7, r.stderr
    err = r.stderr.strip()
    assert "\n" not in err and "install" in err, err
    assert err.startswith("error: no OpenGL backend opens an offscreen context (glfw: "), err
    assert not (tmp_path / "out").exists() or not list((tmp_path / "out").iterdir())
