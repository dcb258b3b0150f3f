"""physics=warp: MuJoCo Warp's rollout (on Warp's CPU device here) against MuJoCo C in float64 and
against MJX's JAX implementation, a short run of every method with it, and what it refuses.

References and tolerances. MuJoCo Warp runs MuJoCo's algorithms (recursive Newton-Euler bias
forces, composite-rigid-body inertia and its factorization, the implicitfast step) on the same
model in float32, so without contacts it differs from MuJoCo C's float64 path by rounding alone,
and the float32 bound of mjx_mips.analysis.replay_bound (tests/test_replay.py derives it term by
term) bounds it per record, joints and end-effector site alike, until the first contact. After
a contact no bound is derived (tests/test_replay.py says why); MuJoCo Warp runs MuJoCo's solver
and line search, and stays ~1e-5 rad of MuJoCo C on hole_insert's motions, which touch a wall
from record 1 to 6 on (MJX's JAX solver: ~1e-4 there, 7e-4 on test_rollout's hole paths, whose
ceiling is 1e-2): the ceiling after a contact is 1e-3 rad. The rounding difference from the JAX
rollout is of the same order as either's from MuJoCo C (~1e-7 rad without contacts on 2 CPU
cores): test_rollout's 1e-4 rad / m holds for both against each other; with contacts MJX's own
ceiling against MuJoCo C, 1e-2 rad. Scores: returns within 1e-4 of MuJoCo C's score of its own
path (measured <= 1.2e-5, with contacts too), the same success.
"""
import dataclasses
import functools
import json
import math
import os

import jax
import numpy as np
import pytest
import yaml

from _cli import ROOT
from _fake_search import cli_run
from _tiers import fast_first
from mjx_mips import warp_physics
from mjx_mips.analysis.replay_bound import rounding_bound
from mjx_mips.experiment import config as config_module
from mjx_mips.experiment.config import LATER_DEFAULTS, experiment_from_config, experiment_from_saved, identity_of
from mjx_mips.methods import make_method, method_names
from mjx_mips.motion import replay
from mjx_mips.promp import sample_weights
from mjx_mips.rollout import check_model, make_rollout
from mjx_mips.tasks import get_task, task_names
from mjx_mips.validation import ConfigError

needs_warp = pytest.mark.skipif(warp_physics.unavailable() is not None, reason=f"physics=warp {warp_physics.unavailable()}")
PHYSICS_TASKS = [n for n in task_names() if get_task(n).physics]
ARMS = ["viapoint", "reach7", "hole", "hole_insert"]  # the four models (the other planar tasks: viapoint's arm)
K = 8  # test_rollout's batch and samples: the JAX rollouts here reuse its compiled programs
CONTACT_CEILING = 1e-3  # rad, Warp against MuJoCo C after a contact (module docstring)
# A pushed box (a free joint) slides under friction: the two solvers' stick and slip part ways by
# more than a joint does (panda_push's 8 samples: 3.4 mm), so its records get MJX's own ceiling
# against MuJoCo C with contacts, 1e-2 (test_panda.py: a push's box path within 1 cm).
FREE_BODY_CEILING = 1e-2


@functools.lru_cache(maxsize=None)
def short(name, horizon=30):
    return dataclasses.replace(get_task(name), horizon=horizon)


def samples(task, k=K, seed=0):
    return np.array(sample_weights(task.init_promp(), jax.random.PRNGKey(seed), k))


def first_contacts(penetration: np.ndarray) -> np.ndarray:
    """[K]: the first record in contact of each row, T where none."""
    inside = penetration > 0
    return np.where(inside.any(1), inside.argmax(1), penetration.shape[1])


def contact_records_agree(a: np.ndarray, c: np.ndarray) -> bool:
    """Warp's records in contact (a [T] bool) are MuJoCo's (c) except next to a record where Warp
    starts or stops touching (tests/test_replay.py: an onset moves by rounding only there)."""
    edges = np.flatnonzero(np.diff(a.astype(int)) != 0) + 1
    near = np.zeros_like(a)
    for e in edges:
        near[max(e - 1, 0): e + 1] = True
    return bool(np.all((a == c) | near))


# ---- against MuJoCo C: the float32 bound ------------------------------------------------------
@needs_warp
@pytest.mark.parametrize("name", ARMS)
def test_warp_stays_within_the_float32_bound_of_mujoco_c(name):
    """4 samples of the initial distribution over 30 records (hole's stay clear of the walls,
    hole_insert's touch them from record 1-6 on): every record before a contact within the bound,
    joints and site; the records in contact MuJoCo's; after a contact within CONTACT_CEILING."""
    task = short(name)
    W = samples(task, 4)
    ro = make_rollout(task, physics="warp")(W)
    mj = replay.mujoco_paths(task, W)
    qadr = list(check_model(task, task.load_model()).qpos_adr)
    q, ee, pen = np.asarray(ro.q_joints, np.float64), np.asarray(ro.ee, np.float64), np.asarray(ro.penetration)
    # the site is where the arm is, never the origin (MJX's drop-in impl="warp" returned all zeros)
    assert np.all(np.isfinite(ee)) and np.linalg.norm(ee, axis=-1).min() > 0.1
    np.testing.assert_array_equal(q[:, 0], np.asarray(ro.q_des[:, 0], np.float64))
    assert np.all(np.asarray(ro.qvel[:, 0]) == 0)
    q_dev, ee_dev = np.abs(q - mj.q[..., qadr]).max(-1), np.linalg.norm(ee - mj.ee, axis=-1)
    for k, w in enumerate(W):
        b = rounding_bound(task, w)
        before = slice(None) if b["first_contact"] is None else slice(0, b["first_contact"])
        assert np.all(q_dev[k][before] <= b["q"][before]), (k, q_dev[k][before].max(), b["q"][before].max())
        assert np.all(ee_dev[k][before] <= b["ee"][before]), (k, ee_dev[k][before].max(), b["ee"][before].max())
        assert contact_records_agree(pen[k] > 0, mj.penetration[k] > 0), (k, np.flatnonzero((pen[k] > 0) != (mj.penetration[k] > 0)))
    assert q_dev.max() < CONTACT_CEILING
    if name == "hole_insert":  # the contact part was exercised
        assert np.all(first_contacts(mj.penetration) < task.horizon)
    s = replay.score(task, mj)
    np.testing.assert_array_equal(np.asarray(ro.success), s["success"])
    assert np.max(np.abs(np.asarray(ro.returns, np.float64) - s["returns"])) < 1e-4


# ---- every physics task: the JAX rollout's records, scores and success ----------------------
@functools.lru_cache(maxsize=None)
def hits(name):
    """Weights whose motion meets the task's targets (tests/_builders.py's hand-built trajectories)."""
    from _builders import through_targets

    return np.asarray(through_targets(get_task(name)))


@needs_warp
@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in ("panda_switch100", "panda_push") else n
                                  for n in PHYSICS_TASKS])  # the full tier: panda_switch100 is panda_reach's robot, the push ~100 s
def test_warp_gives_the_jax_rollouts_records_scores_and_success(name):
    """The initial samples of test_rollout (K = 8, the whole horizon), on viapoint and
    multi_viapoint the first replaced by a motion through the targets (a success)."""
    task = get_task(name)
    W = samples(task)
    if name in ("viapoint", "multi_viapoint"):
        W[0] = hits(name)
    warp_fn = make_rollout(task, physics="warp")
    jx, wa = make_rollout(task)(W), warp_fn(W)
    assert jax.tree.map(lambda x: (x.shape, x.dtype), wa) == jax.tree.map(lambda x: (x.shape, x.dtype), jx)
    mj = replay.mujoco_paths(task, W)
    s = replay.score(task, mj)
    contacts = bool((mj.penetration > 0).any())
    m = task.load_model()
    ceiling = FREE_BODY_CEILING if np.any(m.jnt_type == 0) else CONTACT_CEILING  # 0: mjJNT_FREE
    assert np.all(np.asarray(wa.finite)) and np.all(np.asarray(wa.finite) == np.asarray(jx.finite))
    for field, ref in (("q", mj.q), ("ee", mj.ee)):
        x = np.asarray(getattr(wa, field), np.float64)
        assert np.abs(x - ref).max() < (ceiling if contacts else 1e-4), field
        assert np.abs(x - np.asarray(getattr(jx, field), np.float64)).max() < (1e-2 if contacts else 1e-4), field
    np.testing.assert_array_equal(np.asarray(wa.success), np.asarray(jx.success))
    np.testing.assert_array_equal(np.asarray(wa.success), s["success"])
    if name in ("viapoint", "multi_viapoint"):
        assert bool(wa.success[0])
    gap = np.abs(np.asarray(wa.returns, np.float64) - s["returns"])
    if ceiling is FREE_BODY_CEILING:  # MuJoCo C scores its own box path: each record's reward moves by < 6
        # per unit of state (slopes 2 + 3.5 per m of the box, 1 / pi per rad of its turn, one per rad past a limit)
        assert np.all(gap <= 1e-4 + 6.0 * np.abs(np.asarray(wa.q, np.float64) - mj.q).max(-1).sum(-1))
    else:
        assert np.max(gap) < 1e-4
    if not contacts:
        assert np.max(np.abs(np.asarray(wa.returns) - np.asarray(jx.returns))) < 1e-4
        assert np.all(np.asarray(wa.penetration) == 0)


@needs_warp
def test_a_call_depends_on_its_inputs_alone_and_repeats_bitwise():
    """The Warp data are reset at every call: W1, W2, W1 gives the first answer again, bitwise;
    the same under jit, and with the batch in chunks (lax.map over the FFI call)."""
    task = short("hole_insert")
    W1, W2 = samples(task, 4, seed=0), samples(task, 4, seed=1)
    fn = make_rollout(task, physics="warp")
    a, _, b = fn(W1), fn(W2), fn(W1)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    np.testing.assert_array_equal(np.asarray(jax.jit(lambda w: fn(w).q)(W1)), np.asarray(a.q))
    chunked = make_rollout(task, chunk_size=3, physics="warp")(W1)  # 4 rows: chunks of 3, one padded
    np.testing.assert_array_equal(np.asarray(chunked.q), np.asarray(a.q))


# ---- every method, for real ------------------------------------------------------------------
@needs_warp
@pytest.mark.parametrize("method", fast_first(method_names()))
def test_every_method_finishes_a_short_run_with_warp_physics(tmp_path, capsys, method):
    status, lines = cli_run(capsys, "task=viapoint", "physics=warp", f"method={method}", "batch=16", "mi.n_bins=4",
                            "iterations=2", "progress=false", f"out={tmp_path}")
    assert status == 0, lines
    folder = tmp_path / "viapoint" / make_method(method, 16, get_task("viapoint").n_weights).label / "seed0"
    rows = [json.loads(line) for line in (folder / "metrics.jsonl").read_text().splitlines()]
    assert [r["iteration"] for r in rows] == [0, 1] and rows[-1]["rollouts"] == 32
    assert all(math.isfinite(v) for r in rows for v in r.values() if isinstance(v, (int, float)))
    assert yaml.safe_load((folder / "config.yaml").read_text())["physics"] == "warp"
    assert json.loads((folder / "summary.json").read_text())["method"] == method


# ---- what physics=warp refuses, in one line ------------------------------------------------
def test_without_the_packages_physics_warp_is_one_line_before_anything_compiles(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(warp_physics, "PACKAGES", (("warp-lang", "warp_is_not_here"), ("mujoco-warp", "mujoco_warp_is_not_here")))
    status, lines = cli_run(capsys, "task=viapoint", "physics=warp", "batch=16", "iterations=2", f"out={tmp_path / 'out'}")
    assert status == 2 and lines == ["error: [viapoint/mi_em/seed0] physics='warp': needs warp-lang and mujoco-warp, "
                                     "not installed here: pip install -e \".[warp]\""], lines
    assert not (tmp_path / "out").exists()


def test_settings_physics_warp_cannot_run_with_are_one_line(tmp_path, capsys):
    for args, message in ((["physics=warp", "shard=true"], "error: shard=True: physics=warp runs on one device: shard=true needs physics=jax"),
                          (["physics=mjx"], "error: physics='mjx': choose one of auto, jax, warp")):
        status, lines = cli_run(capsys, "task=viapoint", *args, f"out={tmp_path / 'out'}")
        assert status == 2 and lines == [message], lines
    assert not (tmp_path / "out").exists()


@needs_warp
def test_a_model_warp_cannot_simulate_is_refused_naming_what_it_lacks(tmp_path):
    """MuJoCo Warp has the CG and Newton solvers, not PGS: the model's line says so."""
    t = get_task("viapoint")
    pgs = t.xml_path.read_text().replace('integrator="implicitfast"', 'integrator="implicitfast" solver="PGS"')
    assert "PGS" in pgs
    (tmp_path / "pgs.xml").write_text(pgs)
    with pytest.raises(ConfigError) as e:
        make_rollout(dataclasses.replace(t, name="viapoint_pgs", xml=str(tmp_path / "pgs.xml")), physics="warp")
    message = str(e.value)
    assert "\n" not in message and message.startswith("physics='warp': MuJoCo Warp ") and message.endswith(
        "cannot simulate task 'viapoint_pgs': mjSOL_PGS is unsupported"), message


def test_runs_made_before_the_setting_keep_their_identity():
    """A config.yaml without `physics` (every run before it existed) is a physics=jax run: the
    same identity, so its folder is resumed and skipped as before; physics=warp is another run."""
    exp = experiment_from_config({"task": "viapoint", "batch": 16}, "mi_em")
    config = exp.to_dict()
    assert config["physics"] == "jax" == LATER_DEFAULTS["physics"]
    before = {k: v for k, v in config.items() if k != "physics"}
    assert identity_of(config) == identity_of(before)
    warp = experiment_from_config({"task": "viapoint", "batch": 16, "physics": "warp"}, "mi_em").to_dict()
    assert identity_of(warp) == identity_of(before) | {"physics": "warp"}


def test_physics_auto_is_jax_on_the_cpu_and_the_measured_choice_on_a_gpu(monkeypatch):
    """auto: GPU_PHYSICS's choice per task and K on a GPU (jax past its largest K, for a task it
    does not list, or where MuJoCo Warp is missing), jax on the CPU; a config.yaml without physics
    (a run made before the setting) stays a jax run on a GPU too, whatever GPU_PHYSICS says now.
    The measured table: MuJoCo Warp for hole_insert up to K = 4096, MJX's JAX implementation
    everywhere else; the seeds of a program do not change it."""
    assert experiment_from_config({"task": "viapoint", "batch": 16}, "mi_em").run.physics == "jax"  # this CPU
    monkeypatch.setenv("XLA_PYTHON_CLIENT_MEM_FRACTION", "0.75")  # a user's: the runs below leave it (and this session) alone
    assert [config_module.gpu_physics(t, K) for t, K in (("hole_insert", 4096), ("hole_insert", 4097), ("viapoint", 256),
                                                          ("reach7", 65536), ("hole", 4096))] == ["warp", "jax", "jax", "jax", "jax"]
    monkeypatch.setattr(config_module, "GPU_PHYSICS", {"viapoint": ((1024, "warp"),)})
    monkeypatch.setattr(jax, "default_backend", lambda: "gpu")
    warp = "jax" if warp_physics.missing() else "warp"
    assert config_module.resolve_physics("auto", "viapoint", 16) == warp and config_module.resolve_physics("auto", "reach7", 16) == "jax"
    assert config_module.resolve_physics("auto", "viapoint", 2048) == "jax" and config_module.resolve_physics("jax", "viapoint", 16) == "jax"
    exp = experiment_from_config({"task": "viapoint", "batch": 16}, "mi_em")
    assert exp.run.physics == warp
    assert experiment_from_config({"task": "viapoint", "batch": 16, "n_seeds": 100}, "mi_em").run.physics == warp
    old = {k: v for k, v in exp.to_dict().items() if k != "physics"}
    assert experiment_from_saved(old).run.physics == "jax"
    assert experiment_from_config({"task": "viapoint", "batch": 16, "shard": True}, "mi_em").run.physics == "jax"


# ---- the benchmarks' Warp rows ---------------------------------------------------------------
def _record(impl, physics=None, **values):
    rec = {"task": "reach7", "K": 4096, "T": 100, "impl": impl, "device": "a card (gpu)", "date": "2026-12-22 10:00",
           "command": "python sweeps/bench.py", "versions": {}, "substeps": 2} | values
    return rec if physics is None else rec | {"physics": physics}


def test_the_benchmark_report_has_the_warp_rows_and_names_the_faster_physics(tmp_path):
    """bench_report: a row per physics (records older than physics=warp are jax), the targets
    read off the better one, the faster physics per task by its iteration at K = 4096 (by the
    rollouts' steps/s at the largest K both reached where no iteration was measured)."""
    from mjx_mips.analysis import benchmarks

    recs = [_record("mujoco.rollout (16 threads)", steps_per_s=2e6),
            _record("mjx", K=65536, steps_per_s=5e7, ratio=25.0, compile_s=9.0, rollout_ms=270.0),  # an old record
            _record("mujoco_warp", "warp", K=65536, steps_per_s=2e8, ratio=100.0, compile_s=30.0, rollout_ms=65.0),
            _record("iteration (mi_em)", "jax", iteration_ms=46.0, compile_s=18.0, phases_ms={"rollout_ms": 41.0, "update_ms": 4.0}),
            _record("iteration (mi_em)", "warp", iteration_ms=12.0, compile_s=9.0, phases_ms={"rollout_ms": 8.0, "update_ms": 4.0}),
            _record("seeds (mi_em)", "warp", iteration_ms=80.0, n_seeds=10, seed_iterations_per_s=125.0, compile_s=20.0),
            _record("mjx", task="hole", K=16384, steps_per_s=1e7, ratio=3.0, compile_s=9.0, rollout_ms=600.0),
            _record("mujoco_warp", "warp", task="hole", K=16384, steps_per_s=5e6, ratio=1.5, compile_s=9.0, rollout_ms=1200.0)]
    assert benchmarks.faster_physics(recs) == {
        "hole": {"faster": "jax", "by": 2.0, "what": "steps/s, K = 16384"},
        "reach7": {"faster": "warp", "by": 46.0 / 12.0, "what": "iteration ms, K = 4096"}}
    where = "a card (gpu), 2026-12-22"
    text = benchmarks.report(recs + [_record("mjx", K=65536, steps_per_s=9e8, ratio=1.0, compile_s=1.0, rollout_ms=1.0, device="a CPU (cpu)")])  # no GPU target is a CPU's
    assert f"| {where} | reach7 | jax | 65536 | 99 x 2 | 5e+07 |" in text and f"| {where} | reach7 | warp | 65536 | 99 x 2 | 2e+08 |" in text
    assert f"| reach7 physics steps/s, K = 65536 | >= 2.5e8 | 2e+08 (MuJoCo Warp, {where}) |" in text
    assert f"| one iteration, reach7, K = 4096 (ms) | <= 15 | 12.0 (MuJoCo Warp, {where}) |" in text
    assert f"| {where} | reach7 | warp | 4096 | mi_em | 10 | 125.0 | 80.0 | 20.0 |" in text
    assert "| a card (gpu) | reach7 | warp | 3.83x | iteration ms, K = 4096 |" in text
    assert "| a card (gpu) | hole | jax | 2.00x | steps/s, K = 16384 |" in text
    assert f"| {where} | hole | 16384 | 1e+07 | 5e+06 | jax 2.00x |" in text and f"| {where} | reach7 | 65536 | 5e+07 | 2e+08 | warp 4.00x |" in text
    benchmarks.plot(recs, tmp_path / "benchmarks.png")  # both physics' lines
    assert (tmp_path / "benchmarks.png").stat().st_size > 0


def test_bench_refuses_an_unknown_physics_in_one_line_before_any_work(tmp_path, capsys):
    from mjx_mips.commands import bench

    assert bench.main(["--tasks", "viapoint", "--physics", "jax,mjx", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "error: --physics='jax,mjx': name one or more of jax, warp, mjx-warp, comma-separated" and not (tmp_path / "out").exists()


def test_jax_leaves_room_on_the_gpu_for_warp_unless_the_user_said_otherwise(monkeypatch):
    """A configuration that may simulate with MuJoCo Warp (physics=warp, or auto where GPU_PHYSICS
    names warp for its task and K, batch=auto reading as the GPU's) sets JAX's memory fraction
    before JAX starts; one that cannot, or a user's own fraction, leaves it as it is."""
    from mjx_mips.experiment.config import WARP_JAX_MEMORY_FRACTION, leave_room_for_warp, may_use_warp

    assert [may_use_warp(c) for c in ({"physics": "warp", "task": "viapoint"}, {"task": "hole_insert", "batch": "auto"},
                                      {"task": "hole_insert", "batch": 4096}, {"task": "hole_insert", "batch": 8192},
                                      {"task": "hole_insert", "batch": 256, "shard": True}, {"task": "viapoint"},
                                      {"task": "hole_insert", "batch": 256, "physics": "jax"})] == [True, True, True, False, False, False, False]
    monkeypatch.setenv("XLA_PYTHON_CLIENT_MEM_FRACTION", "recorded")  # so that the test's own setting is undone after it
    monkeypatch.delenv("XLA_PYTHON_CLIENT_MEM_FRACTION")
    assert not leave_room_for_warp([{"task": "viapoint"}]) and "XLA_PYTHON_CLIENT_MEM_FRACTION" not in os.environ
    assert leave_room_for_warp([{"task": "viapoint"}, {"task": "hole_insert"}])
    assert os.environ["XLA_PYTHON_CLIENT_MEM_FRACTION"] == WARP_JAX_MEMORY_FRACTION
    monkeypatch.setenv("XLA_PYTHON_CLIENT_MEM_FRACTION", "0.3")
    assert not leave_room_for_warp([{"physics": "warp"}]) and os.environ["XLA_PYTHON_CLIENT_MEM_FRACTION"] == "0.3"


def test_mjxs_own_warp_route_is_measured_or_refused_in_one_line(tmp_path):
    """bench.py --physics mjx-warp: MJX's impl='warp' route, its rollouts' row (Warp started before
    MJX is imported, in the command's own process); in a process whose MJX was imported without
    warp-lang, the one line saying so."""
    import subprocess
    import sys

    from mjx_mips.analysis.benchmarks import bench_mjx_warp_impl

    if "mujoco.mjx" in sys.modules and not __import__("mujoco.mjx.warp", fromlist=["WARP_INSTALLED"]).WARP_INSTALLED:
        with pytest.raises(ConfigError, match="needs warp-lang imported before mujoco.mjx"):
            bench_mjx_warp_impl(get_task("viapoint"), 2, 1)
    if warp_physics.unavailable():
        pytest.skip(warp_physics.unavailable())
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, str(ROOT / "sweeps" / "bench.py"), "--tasks", "viapoint", "--K", "2", "--repeats", "1",
                        "--skip", "cpu,iteration,em", "--physics", "mjx-warp", "--out", str(out)], capture_output=True, text=True,
                       timeout=900, env=dict(os.environ, JAX_PLATFORMS="cpu"))
    assert r.returncode == 0, r.stderr[-3000:]
    (rec,) = json.loads((out / "benchmarks.json").read_text())
    assert rec["impl"] == "mjx impl=warp" and rec["physics"] == "mjx-warp" and rec["steps_per_s"] > 0 and rec["ee_zero"] is False
