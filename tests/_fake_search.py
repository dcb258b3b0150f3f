"""A search without simulation or compilation, for tests of the command line, the runner's loop and
the run folders (what they do does not depend on what the phases compute).

`make_fake_search` has make_search's signature and returns a Search whose phases are NumPy: the
state is the method's real initial state (so checkpoints have the real structure and
`results.load_run` reads them), the mean moves by a step drawn from the iteration's key, so
seeds differ and a resumed run repeats an uninterrupted one bitwise. `patch(monkeypatch)` puts it
in place of mjx_mips.search.make_search (which `cli.run_experiment` looks up when it runs) and
returns the list of its calls: empty means nothing was built, i.e. nothing compiled.
"""
import jax
import numpy as np

from mjx_mips.search import Sampled, Search, Updated


def make_fake_search(task, method, mi=None, fit_to="desired", chunk_size=None, shard=False, n_seeds=1, physics="jax",
                     interrupt_at=None) -> Search:
    """interrupt_at: the rollout phase of that iteration raises KeyboardInterrupt (as Ctrl-C would);
    physics is taken and not used (nothing is simulated)."""
    S = n_seeds
    host = lambda tree: jax.tree.map(np.asarray, tree)  # noqa: E731

    def init():
        state = host(method.init(task.init_promp()))
        return state if S == 1 else jax.tree.map(lambda x: np.broadcast_to(x, (S,) + x.shape).copy(), state)

    def evaluation(state) -> dict:
        reward = -np.sum(np.asarray(state.promp.mu_w) ** 2, axis=-1)
        return {"mean_traj_reward": reward, "mean_traj_success": np.ones_like(reward)}

    def rollout_phase(state, key, i=0) -> Sampled:
        if i == interrupt_at:
            raise KeyboardInterrupt
        shape = np.shape(state.promp.mu_w)[-1:]
        draw = lambda k: jax.random.normal(k, shape)  # noqa: E731
        W = np.asarray(draw(key) if S == 1 else jax.vmap(draw)(key), dtype=np.float32)
        return Sampled(W, None, state, evaluation(state))

    def update_phase(state, W, rollout) -> Updated:
        mu = (np.float32(0.9) * np.asarray(state.promp.mu_w) + np.float32(0.01) * W).astype(np.float32)
        state = state._replace(promp=state.promp._replace(mu_w=mu))
        reward = -np.sum(mu**2, axis=-1)
        return Updated(state, {"mean_reward": reward, "success_rate": np.zeros_like(reward),
                               "n_diverged": np.zeros(np.shape(reward), np.int32)})

    def evaluate_phase(state, i=0) -> dict:
        return evaluation(state)

    def iteration(state, key, i=0) -> Updated:
        sampled = rollout_phase(state, key, i)
        state, metrics = update_phase(sampled.state, sampled.W, None)
        return Updated(state, metrics | sampled.evaluation)

    return Search(method, init, rollout_phase, update_phase, evaluate_phase, iteration, host)


def patch(monkeypatch, interrupt_at=None) -> list:
    """make_fake_search in place of make_search. -> the list of the calls made to it."""
    import mjx_mips.search

    calls = []

    def fake(*args, **kw):
        calls.append(args)
        return make_fake_search(*args, **kw, interrupt_at=interrupt_at)

    monkeypatch.setattr(mjx_mips.search, "make_search", fake)
    return calls


# ---- the command line in this process, with the fake search (tests/conftest.py's `fake` fixture) -
def cli_run(capsys, *args) -> tuple[int, list[str]]:
    """cli.main as sweeps/run.py calls it. -> (exit status, stderr lines)."""
    from mjx_mips.experiment import cli

    status = cli.main([str(a) for a in args])
    return status, capsys.readouterr().err.strip().splitlines()
