"""A seed that fails in a program of several ends alone: its line, status 3, its last good
checkpoint kept and nothing after it written; the other seeds finish, bitwise as in the same
program where nothing failed (the phases are vmapped over seeds, so no seed reads another's
numbers)."""
import json
import pathlib

import jax
import jax.numpy as jnp
import numpy as np

from _fake_search import cli_run
from mjx_mips.experiment import train
from mjx_mips.experiment.store import read_checkpoint

ARGS = ("task=synthetic", "method=reward_em", "seed=0", "n_seeds=3", "batch=16", "iterations=6", "checkpoint_every=2",
        "progress=false")
FAILING, AT = 1, 3  # seed index 1 (seed1) turns non-finite in iteration 3


def _rows(folder: pathlib.Path) -> list[dict]:
    timing = ("t_rollout_ms", "t_update_ms", "t_iter_ms", "run_id")
    return [{k: v for k, v in json.loads(line).items() if k not in timing}
            for line in (folder / "metrics.jsonl").read_text().splitlines()]


def _poison(monkeypatch):
    """Make the update phase of iteration AT return a NaN mean for seed index FAILING. Its call
    in compile_phases, on the first batch (results discarded), is counted, so iteration i is
    call i + 2."""
    build = train.search_of

    def search_of(exp, task, n_seeds=None, shard=None):
        search = build(exp, task, n_seeds=n_seeds, shard=shard)
        calls = [0]

        def update_phase(state, W, ro):
            new, metrics = search.update_phase(state, W, ro)
            calls[0] += 1
            if calls[0] == AT + 2:
                promp = new.promp._replace(mu_w=new.promp.mu_w.at[FAILING].set(jnp.nan))
                new = new._replace(promp=promp)
            return new, metrics

        return search._replace(update_phase=update_phase)

    monkeypatch.setattr(train, "search_of", search_of)


def test_one_failing_seed_ends_alone_and_the_others_finish_bitwise(tmp_path, capsys, monkeypatch):
    status, lines = cli_run(capsys, *ARGS, f"out={tmp_path / 'clean'}")
    assert status == 0, lines
    _poison(monkeypatch)
    status, lines = cli_run(capsys, *ARGS, f"out={tmp_path / 'failed'}")
    assert status == 3, lines
    errors = [line for line in lines if line.startswith("error:")]
    assert errors == [
        f"error: [synthetic/reward_em/seed1] the search distribution of reward_em became non-finite at iteration {AT}; "
        "the last checkpoint is kept (this seed stopped; the other seeds go on)",
        "error: [synthetic/reward_em] 1 of 3 seeds failed (seed1; each said why above, its last checkpoint kept); "
        "the other 2 finished",
    ], lines
    for seed in (0, 2):
        clean, failed = (tmp_path / which / "synthetic" / "reward_em" / f"seed{seed}" for which in ("clean", "failed"))
        assert _rows(failed) == _rows(clean)
        summaries = [json.loads((f / "summary.json").read_text()) for f in (clean, failed)]
        assert summaries[0]["final_distribution"] == summaries[1]["final_distribution"]
        for name in ("mu_w", "Sigma_w"):
            a, b = (np.asarray(read_checkpoint(f / "checkpoint.npz").arrays[f"state.promp.{name}"]) for f in (clean, failed))
            np.testing.assert_array_equal(a, b)
    seed1 = tmp_path / "failed" / "synthetic" / "reward_em" / "seed1"
    assert not (seed1 / "summary.json").exists()
    assert read_checkpoint(seed1 / "checkpoint.npz").iteration == 2  # the last one before iteration 3
    assert [r["iteration"] for r in _rows(seed1)] == [0, 1, 2]  # nothing of iteration 3 or after
    clean1 = tmp_path / "clean" / "synthetic" / "reward_em" / "seed1"
    assert _rows(seed1) == _rows(clean1)[:3]


def test_a_seed_reset_takes_only_its_slots():
    from mjx_mips.experiment.runner import _reset_seeds

    state = {"a": jnp.arange(6.0).reshape(3, 2), "b": jnp.ones(3)}
    good = jax.tree.map(lambda x: -x, state)
    out = _reset_seeds(state, good, [1])
    np.testing.assert_array_equal(out["a"], [[0, 1], [-2, -3], [4, 5]])
    np.testing.assert_array_equal(out["b"], [1, -1, 1])
