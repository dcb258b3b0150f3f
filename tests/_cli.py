"""Helpers for tests that run `python sweeps/run.py` as a user would, in a subprocess."""
import json
import os
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
RUN = [sys.executable, str(ROOT / "sweeps" / "run.py")]
ENV = dict(os.environ, JAX_PLATFORMS="cpu", PYTHONUNBUFFERED="1")


def _explicit_out(args) -> list:
    """A test's command line names its out= (a tmp folder): the default runs/ may hold a user's runs."""
    if not any(str(a).startswith("out=") for a in args):
        raise ValueError(f"give the command line an out= in the test's tmp folder: {args}")
    return RUN + [str(a) for a in args]


def run_cli(*args, timeout=600, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(_explicit_out(args), capture_output=True, text=True, timeout=timeout, env=ENV, cwd=ROOT, **kw)


def start_cli(*args, **kw) -> subprocess.Popen:
    return subprocess.Popen(_explicit_out(args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=ENV, cwd=ROOT, **kw)


TIMING = {"t_rollout_ms", "t_update_ms", "t_iter_ms", "run_id"}  # what differs between two runs of one configuration


def metrics(folder: pathlib.Path) -> list[dict]:
    """The metrics of a run folder without the wall-clock fields and the run id."""
    rows = [json.loads(line) for line in (folder / "metrics.jsonl").read_text().splitlines()]
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rows]
