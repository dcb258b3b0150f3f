"""sweeps/replay.py: MJX (float32) against plain MuJoCo C (float64) through the same servos.

The bound (`rounding_bound`, whose docstring has it term by term). Both simulators run
the same Euler (implicitfast) step on the same model from the same state with the same controls,
so without contacts the only difference is rounding. Per physics step MJX commits local errors of
a few float32 units (u = 2^-24 = 6e-8) in the controls (a sum of F basis terms: gamma_(F+1)),
the servo force (gamma_4 (kp (|c| + |q|) + kv |v|): the largest term, kp |q| cancels in kp (c - q)),
the bias forces and the inertia solve (gamma_(4 nb + 2 nv), turned into an acceleration error by
|M~^-1| |M~| |qacc|, componentwise) and the Euler update; each propagates through the float64
linearisation of the closed loop, Phi(n, m) = A_(n-1) ... A_m from mujoco.mjd_transitionFD,
and the bound after n steps is |Phi(n, 0)| |e_0| + sum_m |Phi(n, m + 1)| (|B_m| |dc_m| + r_m),
plus |J_site| |e_q| and the float32 kinematics for the end effector. First order (second-order
terms are O((n u)^2)), worst case: every rounding aligned. On the planar arm over 30 records (58
physics steps) it comes to ~1e-4..2e-4 rad and ~1e-4..3e-4 m, on the 7-DoF arm to ~1.5e-5 rad and
~2e-5 m, while the deviations rounding really makes are ~1e-7 (a worst case of aligned roundings
lies ~1e3 above them). A modelling difference lies far above the bound: dropping the velocity
feed-forward (checked below) moves the path by more than 10x the bound.

Contacts (hole). Onset is not smooth: the linearisation does not carry an error across it, and
after it MJX's float32 solver and MuJoCo's stop after the same few iterations (hole.xml:
iterations=4) with residuals neither drives to opt.tolerance, so the step after a contact differs
by more than rounding and no bound is derived there. What is bounded: every record before the
first contact (contact pairs present, none active) by the same rounding bound; and the contact
events: the records in contact agree between the two except next to a record where one of them
starts or stops touching. Before an onset both states are within the bound of each other, so the
signed distance to the wall differs by at most |d dist / d q| times it (~1e-4 m); an onset can
only move where the distance is that close to zero at a record, which for an arm approaching a
wall at cm/s over a 20 ms record is the onset record itself (a grazing contact could linger near
zero longer: that case is asserted, not derived). After contact
the deviation is only reported (sweeps/replay.py, results/replay.md) and test_rollout.py keeps
its measured 1e-2 rad ceiling.
"""
import dataclasses
import functools

import jax
import numpy as np
import pytest

from _builders import fabricate_run
from _tiers import fast_first
from mjx_mips.analysis.replay_bound import rounding_bound
from mjx_mips.commands import replay as replay_command
from mjx_mips.motion import replay
from mjx_mips.promp import sample_weights
from mjx_mips.tasks import get_task

K = 4


@functools.lru_cache(maxsize=None)
def short(name, horizon=30):
    return dataclasses.replace(get_task(name), horizon=horizon)


@functools.lru_cache(maxsize=None)
def planar_case(name):
    task = short(name)
    W = np.asarray(sample_weights(task.init_promp(), jax.random.PRNGKey(0), K))
    return task, W, replay.compare(task, W), [rounding_bound(task, w) for w in W]


@pytest.mark.parametrize("name", fast_first(["viapoint", "reach7"]))
def test_mjx_stays_within_the_float32_rounding_bound(name):
    task, W, r, bounds = planar_case(name)
    for k, b in enumerate(bounds):
        assert b["first_contact"] is None and np.all(np.isfinite(b["q"]))
        assert np.all(r["q_dev_t"][k] <= b["q"]), (k, r["q_dev_t"][k].max(), b["q"].max())
        assert np.all(r["ee_dev_t"][k] <= b["ee"]), (k, r["ee_dev_t"][k].max(), b["ee"].max())
    # the same score of both paths: rewards differ by what the paths do
    np.testing.assert_array_equal(r["success_mjx"], r["success_mujoco"])
    assert np.max(np.abs(r["reward_mjx"] - r["reward_mujoco"])) < 1e-4


def test_the_bound_catches_another_control_law():
    """MuJoCo without the velocity feed-forward (ctrl = q_des): the paths part by > 10x the bound."""
    task, W, r, bounds = planar_case("viapoint")
    lagging = replay.mujoco_paths(dataclasses.replace(task, velocity_feedforward=False), W)
    from mjx_mips.motion.export import mjx_paths

    ee = mjx_paths(task, W)["ee"]
    for k, b in enumerate(bounds):
        assert np.linalg.norm(ee[k] - lagging.ee[k], axis=-1).max() > 10 * b["ee"].max()


@functools.lru_cache(maxsize=None)
def hole_case():
    """8 hole motions from the initial distribution widened x2, simulated in MuJoCo first: two that
    never touch a wall and six that do, but only from record 10 on (a motion that starts inside a
    wall is ejected differently by the two solvers: no rounding argument covers it)."""
    task = get_task("hole")
    pm = task.init_promp()
    W = np.asarray(sample_weights(pm._replace(Sigma_w=4 * pm.Sigma_w), jax.random.PRNGKey(1), 64))
    inside = replay.mujoco_paths(task, W).penetration > 0
    first = np.where(inside.any(1), inside.argmax(1), -1)
    free, late = np.flatnonzero(first < 0), np.flatnonzero(first >= 10)
    # The samples are fixed (PRNGKey(1)); 34 are contact-free and 15 touch from record 10 on. Too
    # few means the hole task changed under this test: a failure, not a skip.
    assert len(free) >= 2 and len(late) >= 6, (
        f"the hole task's widened initial samples gave {len(free)} contact-free and {len(late)} late-contact motions")
    pick = np.concatenate([free[:2], late[:6]])
    return task, W[pick], replay.compare(task, W[pick])


@pytest.mark.slow  # the fast tier: test_rollout's MJX-against-MuJoCo contact check
def test_hole_within_the_bound_until_the_first_contact_and_the_same_contacts():
    task, W, r = hole_case()
    touched = 0
    for k, w in enumerate(W):
        b = rounding_bound(task, w)
        before = slice(None) if b["first_contact"] is None else slice(0, b["first_contact"])
        assert np.all(r["q_dev_t"][k][before] <= b["q"][before])
        assert np.all(r["ee_dev_t"][k][before] <= b["ee"][before])
        a, c = r["penetration_mjx"][k] > 0, r["penetration_mujoco"][k] > 0
        edges = np.flatnonzero(np.diff(a.astype(int)) != 0) + 1  # records where MJX starts or stops touching
        near_edge = np.zeros_like(a)
        for e in edges:
            near_edge[max(e - 1, 0): e + 1] = True
        assert np.all((a == c) | near_edge), (k, np.flatnonzero(a != c))
        touched += bool(c.any())
    assert touched >= 2  # the contact part was exercised


# ---- the command line -------------------------------------------------------------------------
def test_command_line_writes_the_table(tmp_path, capsys):
    run = fabricate_run(tmp_path / "runs", "viapoint")
    out = tmp_path / "replay.md"
    assert replay_command.main([str(run), "--samples", "7", "--out", str(out)]) == 0  # K = 8, as test_rollout's shapes
    text = out.read_text()
    assert text.startswith("# MJX (float32) against MuJoCo C (float64)")
    assert "python sweeps/replay.py" in text and "| viapoint | viapoint/mi_em/seed0 | 1 |" in text
    assert capsys.readouterr().out in text
    row = next(line for line in text.splitlines() if line.startswith("| viapoint | viapoint/"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert abs(float(cells[3]) - float(cells[4])) < 1e-4  # reward MJX, MuJoCo
    assert float(cells[5]) == pytest.approx(abs(float(cells[3]) - float(cells[4])), abs=2e-6)
    assert float(cells[7]) <= float(cells[8])  # the mean's ee deviation within its float32 bound (um)


def test_bad_input_is_one_line(tmp_path, capsys):
    cases = [
        ([str(tmp_path)], f"error: {tmp_path} is not a run folder (no config.yaml)"),
        ([str(tmp_path), "--samples", "-1"], "error: argument --samples: -1 must be >= 0"),
    ]
    synthetic = fabricate_run(tmp_path / "runs", "synthetic")
    cases.append(([str(synthetic)], f"error: {synthetic}: task 'synthetic' has no physics model"))
    empty = tmp_path / "runs" / "viapoint" / "mi_em" / "seed0"
    empty.mkdir(parents=True)
    (empty / "config.yaml").write_text((synthetic / "config.yaml").read_text().replace("synthetic", "viapoint"))
    cases.append(([str(empty)], f"error: {empty} has no checkpoint.npz yet"))
    for argv, message in cases:
        assert replay_command.main(argv) == 2, argv
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and err.strip().startswith(message), (argv, err)


class _Began(Exception):
    """Raised by a stand-in for the replay: the command got past its checks."""


def test_samples_beyond_the_bound_are_one_line_before_any_work(tmp_path, capsys, monkeypatch):
    """--samples 1000000000000 aborted the process in XLA (rc 134): above MAX_SAMPLES it is one
    line, status 2, before anything is simulated."""
    from mjx_mips.commands.common import MAX_SAMPLES

    def began(*args, **kwargs):
        raise _Began

    run = str(fabricate_run(tmp_path / "runs", "viapoint"))
    monkeypatch.setattr(replay_command, "replay", began)
    for n in (10**12, MAX_SAMPLES + 1):
        assert replay_command.main([run, "--samples", str(n)]) == 2
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and err.startswith(f"error: argument --samples: {n} must be <= {MAX_SAMPLES} ("), err
    with pytest.raises(_Began):  # the bound itself is taken
        replay_command.main([run, "--samples", str(MAX_SAMPLES)])
