"""sweeps/export.py: the learned motion out of a run folder as npz or a tidy csv (+ .json), the
samples reproducible from the stated seed, the MJX paths those of the task's own rollout; bad
input one line."""
import json

import jax
import numpy as np
import pandas as pd
import pytest

from mjx_mips.commands import export as export_command
from mjx_mips.motion import export
from mjx_mips.promp import sample_weights
from mjx_mips.rollout import make_rollout
from mjx_mips.tasks import get_task
from _builders import fabricate_run

N = 7  # 1 + 7 rows: the shapes test_rollout compiles for the planar arm


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    return fabricate_run(tmp_path_factory.mktemp("runs"), "viapoint")


@pytest.fixture(scope="module")
def npz(run_folder, tmp_path_factory):
    path = tmp_path_factory.mktemp("out") / "motion.npz"
    assert export_command.main([str(run_folder), "--samples", str(N), "--seed", "3", "--out", str(path)]) == 0
    return dict(np.load(path))


def test_npz_holds_the_mean_the_seeded_samples_and_their_mjx_paths(run_folder, npz):
    from mjx_mips.experiment.results import load_run

    run, task = load_run(run_folder), get_task("viapoint")
    T, D = task.horizon, len(task.joints)
    W = np.concatenate([np.asarray(run.promp.mu_w)[None], np.asarray(sample_weights(run.promp, jax.random.PRNGKey(3), N))])
    np.testing.assert_array_equal(npz["W"], W)
    ro = make_rollout(task)(W)
    for key, want in (("q_des", ro.q_des), ("qd_des", ro.qd_des), ("q_sim", ro.q_joints), ("ee_sim", ro.ee), ("returns", ro.returns)):
        np.testing.assert_array_equal(npz[key], np.asarray(want), err_msg=key)
    np.testing.assert_array_equal(npz["qd_sim"], np.asarray(ro.qvel))  # planar arm: every dof is a task joint
    assert npz["q_des"].shape == (1 + N, T, D) and list(npz["joints"]) == list(task.joints)
    np.testing.assert_allclose(npz["time"], np.arange(T) * task.control_dt)
    assert float(npz["dt"]) == task.control_dt and str(npz["task"]) == "viapoint"
    assert str(npz["run"]) == "viapoint/mi_em/seed0" and int(npz["iteration"]) == 1
    assert int(npz["sample_seed"]) == 3 and int(npz["n_samples"]) == N


def test_csv_is_one_tidy_table_with_its_json(run_folder, npz, tmp_path):
    path = tmp_path / "motion"  # the suffix is added
    assert export_command.main([str(run_folder), "--samples", str(N), "--seed", "3", "--format", "csv", "--out", str(path)]) == 0
    df = pd.read_csv(tmp_path / "motion.csv")
    side = json.loads((tmp_path / "motion.json").read_text())
    T, D = npz["q_des"].shape[1:]
    assert len(df) == (1 + N) * T
    joints = list(npz["joints"])
    assert list(df.columns) == (["sample", "t", "time"] + [f"{f}_{j}" for f in ("q_des", "qd_des", "q_sim", "qd_sim") for j in joints]
                                + ["ee_x", "ee_y", "ee_z"] + [f"ctrl_{a}" for a in npz["actuators"]])
    one = df[(df["sample"] == 2) & (df["t"] == 17)].iloc[0]
    assert one["time"] == pytest.approx(17 * float(npz["dt"]))
    assert one[f"q_des_{joints[1]}"] == pytest.approx(float(npz["q_des"][2, 17, 1]), rel=1e-8)
    assert one["ee_y"] == pytest.approx(float(npz["ee_sim"][2, 17, 1]), rel=1e-8)
    assert side["task"] == "viapoint" and side["run"] == "viapoint/mi_em/seed0" and side["joints"] == joints
    assert side["dt"] == float(npz["dt"]) and side["sample_seed"] == 3 and side["iteration"] == 1
    assert side["returns"] == pytest.approx(npz["returns"].tolist())


def test_bad_input_is_one_line(run_folder, tmp_path, capsys):
    empty = tmp_path / "runs" / "viapoint" / "mi_em" / "seed0"
    empty.mkdir(parents=True)
    (empty / "config.yaml").write_text((run_folder / "config.yaml").read_text())
    for argv, message in [
        ([str(tmp_path)], f"error: {tmp_path} is not a run folder (no config.yaml)"),
        ([str(empty)], f"error: {empty} has no checkpoint.npz yet"),
        ([str(run_folder), "--samples", "-3"], "error: argument --samples: -3 must be >= 0"),
        ([str(run_folder), "--format", "mat"], "error: argument --format: invalid choice: 'mat' (choose from"),
        # PRNGKey keeps 32 bits: 2**32 drew seed 0's samples
        ([str(run_folder), "--seed", str(2**32)], "error: argument --seed: 4294967296 must be < 2**32 = 4294967296 (PRNGKey keeps 32 bits: it would repeat seed 0)"),
    ]:
        assert export_command.main(argv) == 2, argv
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and err.startswith(message), err


def test_an_export_never_replaces_a_run_file(run_folder, tmp_path, capsys):
    """--out naming the run's checkpoint, its summary through the csv's sidecar, or any other
    file inside the run folder but its export.<format> is refused in one line and the run is
    left as it was; an --out that is a folder gets a file named by run inside it."""
    before = {p.name: p.read_bytes() for p in run_folder.iterdir() if p.is_file()}
    for argv in ([str(run_folder / "checkpoint")], [str(run_folder / "checkpoint.npz")],
                 [str(run_folder / "summary"), "--format", "csv"], [str(run_folder / "config.yaml"), "--format", "csv"],
                 [str(run_folder / "checkpoints" / "it1")], [str(run_folder / "new-folder" / "motion")]):
        assert export_command.main([str(run_folder), "--out", *argv]) == 2, argv
        err = capsys.readouterr().err.strip()
        assert "is inside a run folder, whose files are the run's; export writes beside runs" in err and "\n" not in err, err
    assert {p.name: p.read_bytes() for p in run_folder.iterdir() if p.is_file()} == before
    folder = tmp_path / "exports"
    folder.mkdir()
    assert export_command.main([str(run_folder), "--out", str(folder)]) == 0
    assert [p.name for p in folder.iterdir()] == ["viapoint-mi_em-seed0.npz"]


def test_an_out_that_is_a_pipe_or_a_device_is_never_replaced(run_folder, tmp_path, capsys):
    """--out naming a named pipe (as /dev/full names a device): one line, status 6, before the
    work, and the pipe is still a pipe; store.atomic_write itself refuses to rename over it (it
    used to replace the node with a regular file)."""
    import os
    import stat

    from mjx_mips.experiment.store import atomic_write

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    for fmt in ("npz", "csv"):
        assert export_command.main([str(run_folder), "--format", fmt, "--out", str(fifo)]) == 6, fmt
        err = capsys.readouterr().err.strip()
        assert err == f"error: cannot write --out={fifo}: it is not a regular file (a device, pipe or socket is never replaced)", err
    with pytest.raises(OSError, match="is not a regular file"):
        atomic_write(fifo, b"new")
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode) and sorted(p.name for p in tmp_path.iterdir()) == ["pipe"]


def _replay_from_the_file(npz, shift: int = 0) -> np.ndarray:
    """q of the controlled joints [S, T, D], simulated in MuJoCo C from the export alone and the
    MJCF it names, by the hold convention it states (shift = 1: each command one record late)."""
    import pathlib

    import mujoco

    import mjx_mips.tasks

    m = mujoco.MjModel.from_xml_path(str(pathlib.Path(mjx_mips.tasks.__file__).parent / "assets" / str(npz["mjcf"])))
    d = mujoco.MjData(m)
    jq = [m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, str(j))] for j in npz["joints"]]
    S, T = npz["ctrl"].shape[:2]
    out = np.zeros((S, T, len(jq)))
    for k in range(S):
        mujoco.mj_resetData(m, d)
        d.qpos[:] = npz["qpos0"][k]
        out[k, 0] = d.qpos[jq]
        for t in range(1, T):
            d.ctrl[:] = npz["ctrl"][k, t - shift]
            for _ in range(int(npz["substeps"])):
                mujoco.mj_step(m, d)
            out[k, t] = d.qpos[jq]
    return out


def test_the_export_alone_replays_in_mujoco_c_to_the_float32_bound(npz):
    """The servo command, gains, initial state and hold convention the export states are all a
    replay needs: MuJoCo C (float64) driven from the file reproduces MJX's q_sim within the
    first-order float32 rounding bound of each sample's path (mjx_mips.analysis.replay_bound,
    derived term by term there; viapoint has no contacts), and the same replay with each command
    held one record late leaves the bound by far, so the convention is what is tested."""
    import mujoco

    from mjx_mips.analysis.replay_bound import rounding_bound
    from mjx_mips.backend import model_fingerprint

    task = get_task("viapoint")
    m = task.load_model()
    assert str(npz["mjcf"]) == "planar5.xml" and str(npz["mjcf_sha1"]) == model_fingerprint(m)
    assert [str(a) for a in npz["actuators"]] == [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in range(m.nu)]
    np.testing.assert_array_equal(npz["kp"], m.actuator_gainprm[:, 0])
    np.testing.assert_array_equal(npz["kv"], -m.actuator_biasprm[:, 2])
    assert int(npz["substeps"]) * float(npz["physics_dt"]) == pytest.approx(float(npz["dt"]))
    q = _replay_from_the_file(npz)
    late = _replay_from_the_file(npz, shift=1)
    for k in range(q.shape[0]):
        bound = rounding_bound(task, npz["W"][k])["q"]
        assert np.all(np.isfinite(bound))
        dev = np.abs(q[k] - npz["q_sim"][k]).max(axis=1)
        assert np.all(dev <= bound), (k, float((dev / bound).max()))
        assert np.abs(late[k] - npz["q_sim"][k]).max(axis=1).max() > 10 * bound.max()


def test_the_csv_sidecar_states_the_servo_law(run_folder, tmp_path):
    path = tmp_path / "motion.csv"
    assert export_command.main([str(run_folder), "--format", "csv", "--out", str(path)]) == 0
    side = json.loads(path.with_suffix(".json").read_text())
    assert side["hold"] == export.HOLD and side["mjcf"] == "planar5.xml" and len(side["kp"]) == len(side["actuators"])
    import hashlib

    assert side["csv_sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()  # the pair matches
    df = pd.read_csv(path)
    assert [c for c in df.columns if c.startswith("ctrl_")] == [f"ctrl_{a}" for a in side["actuators"]]


class _Began(Exception):
    """Raised by a stand-in for the export: the command got past its checks."""


def test_samples_beyond_the_bound_are_one_line_before_any_work(run_folder, tmp_path, capsys, monkeypatch):
    """--samples 1000000000000 aborted the process in XLA (rc 134, `Check failed:
    buffer_.IsConcrete()`): above MAX_SAMPLES it is one line, status 2, before anything is drawn."""
    from mjx_mips.commands.common import MAX_SAMPLES

    def began(*args, **kwargs):
        raise _Began

    monkeypatch.setattr(export_command, "export_arrays", began)
    for n in (10**12, MAX_SAMPLES + 1):
        assert export_command.main([str(run_folder), "--samples", str(n), "--out", str(tmp_path / "m.npz")]) == 2
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and err.startswith(f"error: argument --samples: {n} must be <= {MAX_SAMPLES} ("), err
    assert not list(tmp_path.iterdir())
    with pytest.raises(_Began):  # the bound itself is taken
        export_command.main([str(run_folder), "--samples", str(MAX_SAMPLES), "--out", str(tmp_path / "m.npz")])


def test_the_samples_bound_keeps_every_tasks_sampled_arrays_int32_indexable():
    """MAX_SAMPLES's derivation (commands/common.py): 1 + n <= 2**16 rows, each task's row of a
    sampled array T * w <= 2**15 values (w: joints, qpos, qvel, actuators, the end effector's 3;
    and the M weights), so every array stays below 2**31 elements."""
    from mjx_mips.commands.common import MAX_SAMPLES
    from mjx_mips.tasks import task_names

    assert MAX_SAMPLES + 1 == 2**16
    for name in task_names():
        task = get_task(name)
        m = task.load_model()
        w = max(len(task.joints), 3, *((m.nq, m.nv, m.nu) if m is not None else ()))
        assert task.horizon * w <= 2**15 and task.n_weights <= 2**15, name
        assert (1 + MAX_SAMPLES) * task.horizon * w < 2**31, name
