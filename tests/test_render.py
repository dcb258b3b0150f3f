"""sweeps/render.py without a GL context: the filmstrip layout, the camera choice, bad input.
(The rendering itself needs OpenGL; results/render/ holds what it made.)"""
import numpy as np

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
