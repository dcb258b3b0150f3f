"""sweeps/render.py without a GL context: the filmstrip layout, the camera choice, bad input.
(The rendering itself needs OpenGL; results/render/ holds what it made.)"""
import numpy as np
import pytest

from mjx_mips.sweeps import render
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
    assert render.main([str(tmp_path)]) == 2
    assert capsys.readouterr().err.strip() == f"error: {tmp_path} is not a run folder (no config.yaml)"


def test_mp4_holds_the_frames_written(tmp_path):
    """save_mp4 (imageio-ffmpeg, H.264 yuv420p), read back: frame count, size (odd sizes padded to
    even) and colours within the codec's loss."""
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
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
        assert render.main(argv) == 2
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
