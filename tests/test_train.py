"""mjx_mips.train: a whole search from Python. Its numbers are the command line's (one loop,
`train.steps`), its settings are checked as the command line's, and the README's example runs."""
import json
import pathlib
import re

import numpy as np
import pytest

from _fake_search import cli_run
from mjx_mips import train
from mjx_mips.validation import ConfigError

README = pathlib.Path(__file__).resolve().parent.parent / "README.md"
ARGS = {"iterations": 4, "batch": 16, "params": {"epsilon": 0.7}}


def _rows(folder: pathlib.Path) -> list[dict]:
    return [json.loads(line) for line in (folder / "metrics.jsonl").read_text().splitlines()]


@pytest.mark.parametrize("n_seeds", [1, 2])
def test_train_gives_the_command_lines_numbers_bitwise(tmp_path, capsys, n_seeds):
    """The real search on synthetic, in this process: every metric of every iteration and the final
    distribution's evaluation equal what `python sweeps/run.py` logged with the same settings
    (both go through train.steps; float32 values written as JSON floats read back exactly)."""
    status, lines = cli_run(capsys, "task=synthetic", "batch=16", "iterations=4", "method.epsilon=0.7", "seed=3",
                            f"n_seeds={n_seeds}", "progress=false", f"out={tmp_path}")
    assert status == 0, lines
    result = train("synthetic", "mi_em", seed=3, n_seeds=n_seeds, **ARGS)
    assert result.experiment.run.seed == 3 and result.experiment.params.epsilon == 0.7
    for s in range(n_seeds):
        folder = tmp_path / "synthetic" / "mi_em" / f"seed{3 + s}"
        rows = _rows(folder)
        summary = json.loads((folder / "summary.json").read_text())
        assert len(rows) == 4
        for key, values in result.metrics.items():
            mine = values if n_seeds == 1 else values[:, s]
            assert mine.shape == (4,), key
            assert [float(v) if isinstance(r[key], float) else int(v) for v, r in zip(mine, rows)] == [r[key] for r in rows], key
        final = {k: float(np.asarray(v).reshape(-1)[s]) for k, v in result.final.items()}
        assert final == summary["final_distribution"]
    mu = np.asarray(result.promp.mu_w)
    from mjx_mips.tasks import get_task

    assert mu.shape == ((n_seeds,) if n_seeds > 1 else ()) + (get_task("synthetic").n_weights,)


def test_steps_resumed_at_i_continue_as_one_loop():
    """Iteration i draws from fold_in(key, i): steps from 0 to 4 equal steps 0-2, then 2-4 from the state after 2."""
    from mjx_mips.experiment.train import experiment, search_of, steps
    from mjx_mips.search import seed_keys
    from mjx_mips.tasks import get_task

    exp = experiment("synthetic", "reward_em", iterations=4, batch=16)
    search = search_of(exp, get_task("synthetic"))
    keys, state = seed_keys(0), search.init()
    whole = [float(s.metrics["mean_reward"]) for s in steps(search, state, keys, 0, 4)]
    first = list(steps(search, state, keys, 0, 2))
    rest = list(steps(search, first[-1].state, keys, 2, 4))
    assert [s.iteration for s in first + rest] == [0, 1, 2, 3]
    assert [float(s.metrics["mean_reward"]) for s in first + rest] == whole
    assert all(s.rollout_s > 0 and s.update_s > 0 for s in rest)


@pytest.mark.parametrize("call, message", [
    (lambda: train("synthetic", "mi_em", iterations=0), "iterations=0: must be an integer >= 1"),
    (lambda: train("nowhere"), "task='nowhere': choose one of"),
    (lambda: train("synthetic", "mi_emm"), "method='mi_emm'"),
    (lambda: train("synthetic", params={"epsilonn": 0.5}), "epsilonn"),
    (lambda: train("synthetic", mi={"n_bins": 0}), "mi.n_bins=0"),
    (lambda: train("synthetic", out="runs"), "out='runs': train writes no run folder"),
    (lambda: train("synthetic", batchh=8), "batchh"),
    (lambda: train("synthetic", params=[1, 2]), "params=[1, 2]: must be a mapping of setting names to values, e.g. {'epsilon': 0.5}"),
    (lambda: train("synthetic", mi=[1]), "mi=[1]: must be a mapping of setting names to values, e.g. {'n_bins': 8}"),
    (lambda: train("synthetic", params={"epsilon": np.float32("nan")}), "method.epsilon=np.float32(nan): must be a finite number"),
    (lambda: train("synthetic", params={"epsilon": np.bool_(True)}), "method.epsilon=np.True_: must be a finite number"),
    # issue 46: a key that is no name was a TypeError; physics=warp on a task without a model ran as jax
    (lambda: train("synthetic", params={1: 2}), "method.1=2: a setting is named by a string (a key of its mapping)"),
    (lambda: train("synthetic", mi={None: 3}), "mi.None=3: a setting is named by a string"),
    (lambda: train("synthetic", physics="warp"), "physics='warp': task synthetic has no physics model to simulate"),
    (lambda: train("synthetic", "mi_em_cond", params={"memory": "test", "alpha": 1e-39}),
     "method.alpha=1e-39: must be >= 1.175494e-38 (float32's smallest normal number; less is 0 on the device)"),
])
def test_bad_settings_are_one_line_errors_before_anything_runs(call, message):
    with pytest.raises(ConfigError) as e:
        call()
    assert message in str(e.value) and "\n" not in str(e.value), str(e.value)


def test_numpy_scalars_are_settings_as_pythons_numbers_are():
    """np.float32(0.5) was refused as "must be a finite number" (only Python's float passed): NumPy's
    scalars are numbers.Real, and come back as Python's (the same Experiment, the same identity)."""
    from mjx_mips.experiment.train import experiment

    mine = experiment("synthetic", "mi_em", iterations=np.int64(3), batch=np.int32(16), params={"epsilon": np.float32(0.5)},
                      mi={"miller_madow": np.bool_(True)})
    plain = experiment("synthetic", "mi_em", iterations=3, batch=16, params={"epsilon": 0.5}, mi={"miller_madow": True})
    assert mine == plain and mine.identity() == plain.identity()
    assert type(mine.params.epsilon) is float and type(mine.run.iterations) is int and mine.mi.miller_madow is True


def test_a_search_that_fails_raises_where_the_command_line_exits_3(tmp_path, capsys):
    """reward_em with a floor of 1e19 on the std diverges every rollout at iteration 1:
    sweeps/run.py exits 3 there; train returned normally with a best reward of -inf. It raises
    SearchFailed (a RunError of exit status 3), one line naming the seed, the iteration and why."""
    from mjx_mips.experiment.train import SearchFailed

    status, lines = cli_run(capsys, "task=synthetic", "method=reward_em", "method.min_std=1e19", "batch=16", "iterations=3",
                            "progress=false", f"out={tmp_path}")
    assert status == 3 and "all 16 rollouts diverged (non-finite state) at iteration 1" in lines[-1], lines
    with pytest.raises(SearchFailed) as e:
        train("synthetic", "reward_em", params={"min_std": 1e19}, iterations=3, batch=16)
    assert e.value.exit_status == 3 and e.value.failed == {0: (1, "all 16 rollouts diverged (non-finite state)")}
    assert str(e.value) == ("synthetic/reward_em: the search failed, as sweeps/run.py's run fails (exit status 3): seed 0 at "
                            "iteration 1: all 16 rollouts diverged (non-finite state)")
    assert len(e.value.trained.metrics["mean_reward"]) == 2 and e.value.trained.final == {}  # stopped: no seed left


def test_a_failed_seed_of_several_is_named_and_the_others_run_to_the_end(monkeypatch):
    """n_seeds = 2, seed 1's distribution turned NaN by its second update (the fake search, poisoned):
    SearchFailed names seed 1 and iteration 1 only; seed 0 ran all 4 iterations, its results in
    .trained."""
    import mjx_mips.search
    from _fake_search import make_fake_search
    from mjx_mips.experiment.train import SearchFailed

    def poisoned(*args, **kw):
        search, updates = make_fake_search(*args, **kw), []

        def update_phase(state, W, rollout):
            state, metrics = search.update_phase(state, W, rollout)
            updates.append(1)
            if len(updates) == 2:  # iteration 1
                mu = np.array(state.promp.mu_w)
                mu[1] = np.nan
                state = state._replace(promp=state.promp._replace(mu_w=mu))
            return state, metrics

        return search._replace(update_phase=update_phase)

    monkeypatch.setattr(mjx_mips.search, "make_search", poisoned)
    with pytest.raises(SearchFailed) as e:
        train("synthetic", "mi_em", iterations=4, batch=16, seed=7, n_seeds=2)
    ((seed, (iteration, why)),) = e.value.failed.items()
    assert (seed, iteration, why) == (8, 1, "the search distribution of mi_em became non-finite")
    assert f"seed 8 at iteration 1: {why} (the other seeds ran to the end: SearchFailed.trained holds them)" in str(e.value)
    trained = e.value.trained
    assert trained.metrics["mean_reward"].shape == (4, 2) and np.all(np.isfinite(trained.metrics["mean_reward"][:, 0]))
    assert np.isfinite(trained.final["mean_traj_reward"][0])


def _readme_example() -> str:
    m = re.search(r"<!-- train-example -->\n```python\n(.*?)```", README.read_text(), re.S)
    assert m, "README.md lost its mjx_mips.train example"
    return m.group(1)


def _run_example(code: str, folder: pathlib.Path, monkeypatch, capsys) -> str:
    monkeypatch.chdir(folder)  # it saves mu_w.npy in the working directory
    exec(compile(code, "README.md", "exec"), {})
    assert (folder / "mu_w.npy").exists()
    return capsys.readouterr().out


def test_the_readme_example_runs_small(tmp_path, monkeypatch, capsys):
    """The README's example on synthetic with a smaller budget (its fast twin of the slow test below)."""
    code = _readme_example()
    assert len(code.strip().splitlines()) <= 10
    small = code.replace('"viapoint"', '"synthetic"').replace("iterations=40", "iterations=3").replace("batch=256", "batch=16")
    assert small != code
    out = _run_example(small.replace("[40]", "[3]"), tmp_path, monkeypatch, capsys)
    assert re.fullmatch(r"reward -?\d+\.\d{3} -> -?\d+\.\d{3}, success [01]\n", out), out


@pytest.mark.slow
def test_the_readme_example_runs_as_printed_and_learns(tmp_path, monkeypatch, capsys):
    """The README's example exactly as printed: viapoint, 40 iterations of mi_em at K = 256, learns
    (the mean trajectory's reward rises; the CPU sweep's mi_em reaches success by then)."""
    out = _run_example(_readme_example(), tmp_path, monkeypatch, capsys)
    first, last = map(float, re.match(r"reward (\S+) -> (\S+),", out).groups())
    assert last > first, out


@pytest.mark.parametrize("n_seeds", [1, 2])
def test_compile_phases_compiles_each_phase_once_and_changes_no_number(n_seeds):
    """compile_phases compiles the update phase once, on the first batch (the loop after it
    compiles nothing more), and the iterations after it are bitwise those of a loop that
    compiles as it goes."""
    import jax

    from mjx_mips.experiment.train import compile_phases, experiment, search_of, seed_keys_of, steps
    from mjx_mips.tasks import get_task

    exp = experiment("synthetic", "mi_em", batch=16, n_seeds=n_seeds, params={"epsilon": 0.7})
    task = get_task("synthetic")
    runs = []
    for ahead in (True, False):
        search = search_of(exp, task)
        state, keys = search.init(), seed_keys_of(exp)
        if ahead:
            compile_phases(search, state, keys, 0)
            assert search.update_phase._cache_size() == 1
        rows = [jax.device_get(step.metrics) for step in steps(search, state, keys, 0, 2)]
        assert search.update_phase._cache_size() == 1
        runs.append(rows)
    for a, b in zip(*runs):
        assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)

class _Compiled:
    """The names of the programs JAX lowers and compiles (or reads from the persistent cache)
    while it is entered: what a process had not made already."""

    def __enter__(self):
        import logging

        import jax

        self.names, self._level = [], logging.getLogger("jax").level

        class Handler(logging.Handler):
            def emit(inner, record):
                message = record.getMessage()
                if message.startswith("Compiling "):
                    self.names.append(message.split()[1].removeprefix("jit(").removesuffix(")"))

        self._handler, self._log = Handler(), jax.config.jax_log_compiles
        logging.getLogger("jax").addHandler(self._handler)
        jax.config.update("jax_log_compiles", True)
        return self.names

    def __exit__(self, *exc):
        import logging

        import jax

        jax.config.update("jax_log_compiles", self._log)
        logging.getLogger("jax").removeHandler(self._handler)


def test_searches_on_one_task_k_and_seed_count_share_their_compiled_programs():
    """What a study's next command line compiles in the same process (mjx_mips.search.shared):
    another method's search on the same task, K and seeds compiles only its update phase (the
    rollout's programs and the sampling are the first's, both methods sampling alike); the
    first configuration again compiles nothing; another K compiles the sampling and the rollout
    again. The numbers are those of a search made alone (the same programs)."""
    import jax

    from mjx_mips.experiment.train import compile_phases, experiment, search_of, seed_keys_of, steps
    from mjx_mips.tasks import get_task

    task = get_task("synthetic")
    common = dict(batch=24, n_seeds=2, params={"min_std": 0.02})

    def first_rows(exp):
        search = search_of(exp, task)
        state, keys = search.init(), seed_keys_of(exp)
        compile_phases(search, state, keys, 0)
        return [jax.device_get(step.metrics) for step in steps(search, state, keys, 0, 2)]

    a = experiment("synthetic", "reward_em", **common)
    rows_a = first_rows(a)
    with _Compiled() as names:
        first_rows(experiment("synthetic", "pi2", **common))
    assert names == ["update_one"], names
    with _Compiled() as names:
        again = first_rows(a)
    assert names == [], names
    for x, y in zip(rows_a, again):
        assert x.keys() == y.keys() and all(np.array_equal(x[k], y[k]) for k in x)
    with _Compiled() as names:
        first_rows(experiment("synthetic", "reward_em", **(common | {"batch": 32})))
    assert {"sample", "prepare", "finish", "split", "update_one"} <= set(names), names
