"""Helpers for tests that run `python sweeps/run.py` as a user would, in a subprocess."""
import json
import os
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
RUN = [sys.executable, str(ROOT / "sweeps" / "run.py")]
ENV = dict(os.environ, JAX_PLATFORMS="cpu", PYTHONUNBUFFERED="1")


def run_cli(*args, timeout=600, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(RUN + list(args), capture_output=True, text=True, timeout=timeout, env=ENV, cwd=ROOT, **kw)


def start_cli(*args) -> subprocess.Popen:
    return subprocess.Popen(RUN + list(args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=ENV, cwd=ROOT)


TIMING = {"t_rollout_ms", "t_update_ms", "t_iter_ms", "run_id"}  # what differs between two runs of one configuration


def metrics(folder: pathlib.Path) -> list[dict]:
    """The metrics of a run folder without the wall-clock fields and the run id."""
    rows = [json.loads(line) for line in (folder / "metrics.jsonl").read_text().splitlines()]
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rows]
