"""The command line of `sweeps/run.py`: check every job of a (multi)run, then let Hydra run them.

    python sweeps/run.py task=viapoint                               # defaults: method=mi_em, seed=0
    python sweeps/run.py task=reach7 method=reward_em method.weights=reward batch=4096
    python sweeps/run.py -m task=viapoint,reach7 method=mi_em,pi2 seed=0 n_seeds=5

Before anything compiles, every job of the command line is composed (Hydra's compose API, the
jobs as Hydra's basic sweeper expands them: the cartesian product of the swept values, in the
order given) and checked (`experiment_from_config`), and its run folders are checked for
conflicts with results already there. A bad value prints one line naming it and what is allowed
and exits with status 2 (debug=true shows the traceback); then `hydra.main` runs the jobs through
whatever launcher the command line picks. Every failure ends in one line and the exit status of
EXIT_STATUS. Hydra's configuration is the primary config that `register_hydra_configs` puts in
its ConfigStore (no config files), and only Hydra's public API is used.
"""
from __future__ import annotations

import itertools
import os
import pathlib
import sys

from mjx_mips.experiment.config import DEFAULT_METHOD, Experiment, check_key, experiment_from_config, register_hydra_configs
from mjx_mips.experiment.runner import RunError, check_folders, execute
from mjx_mips.validation import ConfigError

# Exit statuses of sweeps/run.py (a multirun exits with the largest of its runs').
EXIT_STATUS = {
    0: "every run finished (or had finished already)",
    1: "an unexpected error (a bug: debug=true shows the traceback)",
    2: "bad input: a setting, an override or a run folder holding another configuration; nothing ran",
    3: "a run failed: every rollout diverged or the search distribution became non-finite (the others ran)",
    4: "a run folder is being written by another process",
    5: "a run folder is damaged or inconsistent (nothing was deleted; overwrite=true starts it again)",
    6: "out of resources: a file could not be written (disk full, read-only) or the device ran out of memory",
    130: "interrupted (Ctrl-C); rerun the same command to resume",
}
EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT, EXIT_RUN_FAILED, EXIT_RESOURCES, EXIT_INTERRUPTED = 0, 1, 2, 3, 6, 130


# Hydra's command-line flags that take a value (the next word, or after "=").
_FLAGS_WITH_VALUE = {"--cfg", "-c", "--package", "-p", "--config-name", "-cn", "--config-path", "-cp",
                     "--config-dir", "-cd", "--experimental-rerun", "--shell-completion", "-sc", "--info", "-i"}


def override_words(argv: list[str]) -> list[str]:
    """The overrides of a command line: every word but Hydra's flags and their values."""
    words, skip = [], False
    for a in argv:
        if skip:
            skip = False
        elif a.startswith("-"):
            skip = a in _FLAGS_WITH_VALUE and a not in ("--info", "-i")
        else:
            words.append(a)
    return words


def parse_overrides(argv: list[str]):
    """Hydra's own parse of the command line's overrides (its flags left out)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    parser, parsed = OverridesParser.create(), []
    for arg in override_words(argv):
        try:
            parsed += parser.parse_overrides([arg])
        except HydraException as e:
            raise ConfigError("override", arg, f"malformed: {str(e).splitlines()[0]}") from None
    seen = set()
    for o in parsed:
        key = o.get_key_element()
        if key in seen:
            raise ConfigError(key, _shown(o), f"{key} is given twice; give each setting once")
        seen.add(key)
    return parsed


def _shown(o) -> str:
    """An override's value as typed (a sweep's too), for messages."""
    return o.get_value_element_as_str() if not o.is_sweep_override() else (o.input_line or "").partition("=")[2]


def _values(o) -> list[str]:
    """The values of an override, as strings Hydra parses back: each of a sweep's, or the one."""
    if not o.is_sweep_override():
        return [o.get_value_element_as_str()]
    if not o.is_discrete_sweep():  # interval(...): only a search sweeper can sample it
        raise ConfigError(o.get_key_element(), _shown(o), "an interval sweep is not a list of runs: give the values, e.g. 1,2,3 or range(1,4)")
    from hydra.core.override_parser.types import Glob

    if isinstance(o.value(), Glob):
        raise ConfigError(o.get_key_element(), _shown(o), "glob sweeps are not supported: list the values, e.g. method=mi_em,pi2")
    values = list(o.sweep_string_iterator())
    if not values:
        raise ConfigError(o.get_key_element(), _shown(o), "the sweep is empty: give at least one value")
    return values


def job_overrides(parsed) -> list[list[str]]:
    """Every job of a (multi)run, as Hydra's basic sweeper expands it: the cartesian product of
    each key's values, keys in the order given, the first key outermost. -> one override list each."""
    lists = [[f"{o.get_key_element()}={v}" for v in _values(o)] for o in parsed if not o.get_key_element().startswith("hydra")]
    return [list(job) for job in itertools.product(*lists)] or [[]]


def compose_job(overrides: list[str]) -> tuple[dict, str]:
    """The composed config of one job as a plain dict, and its method. Raises ConfigError."""
    from hydra import compose, initialize
    from hydra.errors import HydraException
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    try:
        with initialize(config_path=None, version_base=None):
            cfg = compose(config_name="config", overrides=overrides, return_hydra_config=True)
        method = cfg.hydra.runtime.choices.method
        raw = OmegaConf.to_container(cfg, resolve=True)
    except (HydraException, OmegaConfBaseException) as e:
        raise ConfigError("override", " ".join(overrides), str(e).splitlines()[0]) from None
    raw.pop("hydra", None)
    return raw, method


def check_keys(parsed, multirun: bool) -> None:
    """Every override names a setting of the method(s) it applies to (`config.check_key`), sets
    (not adds or deletes) it, and sweeps only under -m. Done before Hydra composes, whose own
    messages span several lines."""
    from mjx_mips.methods import get_method

    methods = [DEFAULT_METHOD]
    for o in parsed:
        if o.get_key_element() == "method":
            methods = _values(o)
    for m in methods:
        get_method(m)  # an unknown method: its one-line ConfigError
    for o in parsed:
        key = o.get_key_element()
        if key.startswith(("+", "~")):
            raise ConfigError(key, _shown(o), "settings can be set, not added (+) or deleted (~)")
        if key.startswith("hydra"):  # hydra.*, hydra/launcher=...: Hydra's own
            continue
        if o.is_sweep_override() and not multirun:
            raise ConfigError(key, _shown(o), "several values are a sweep: add -m to run each")
        check_key(key, _shown(o), methods)


def check_out_writable(out: str) -> None:
    """out= is a folder this process can write into, or can be made in one. Raises ConfigError."""
    path = pathlib.Path(out).absolute()
    probe = path
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise ConfigError("out", out, f"{probe} is a file, not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise ConfigError("out", out, f"{probe} is not writable")


def is_multirun(argv: list[str]) -> bool:
    return any(a in ("-m", "--multirun") for a in argv)


def validate_all(argv: list[str]) -> list[Experiment]:
    """Check every job of the command line and its run folders before any job runs."""
    register_hydra_configs()
    parsed = parse_overrides(argv)
    check_keys(parsed, is_multirun(argv))
    exps = [experiment_from_config(*compose_job(job)) for job in job_overrides(parsed)]
    for out in sorted({e.run.out for e in exps}):
        check_out_writable(out)
    check_folders(exps)
    return exps


def _wants_debug(argv: list[str]) -> bool:
    try:
        parsed = parse_overrides(argv)
    except ConfigError:
        return False
    return any(o.get_key_element() == "debug" and o.value() is True for o in parsed)


def run_experiment(exp: Experiment) -> list[dict]:
    """Build the task, method and search of exp and run it. -> the seeds' summaries."""
    from mjx_mips.methods import get_method
    from mjx_mips.search import make_search
    from mjx_mips.tasks import get_task

    try:
        task = get_task(exp.run.task)
        method = get_method(exp.method)(exp.params, exp.run.batch, task.n_weights)
        # Built now, so that an MJCF error is a one-line ConfigError before any folder is touched
        make = lambda n: make_search(task, method, exp.mi, exp.run.fit_to, exp.run.chunk, exp.run.shard, n)  # noqa: E731
        make(1)
    except ConfigError:
        raise
    except (ValueError, FileNotFoundError) as e:
        raise ConfigError("task", exp.run.task, str(e).splitlines()[0]) from e
    return execute(exp, make)


def failure(e: BaseException, exp: Experiment | None = None) -> tuple[int, str]:
    """The exit status and one-line message of an exception a run ended with."""
    where = f"[{exp.name}] " if exp is not None else ""
    first = str(e).splitlines()[0] if str(e) else ""
    if isinstance(e, ConfigError):
        return EXIT_BAD_INPUT, f"{where}{first}"
    if isinstance(e, RunError):
        return e.exit_status, f"{where}{first}" if not first.startswith("[") else first
    if isinstance(e, OSError):
        target = f" {e.filename}" if getattr(e, "filename", None) else ""
        return EXIT_RESOURCES, f"{where}cannot write{target}: {e.strerror or first}; finished work and the last checkpoint are kept"
    if "RESOURCE_EXHAUSTED" in first or "out of memory" in first.lower():
        batch = exp.run.batch if exp is not None else "?"
        return EXIT_RESOURCES, (f"{where}out of device memory at batch={batch}: set chunk= (e.g. chunk=1024) to simulate "
                                "fewer worlds at a time, or a smaller batch=")
    return EXIT_INTERNAL, f"{where}unexpected {type(e).__name__}: {first} (debug=true shows the traceback)"


def main(argv: list[str]) -> int:
    """Validate, then run every job through Hydra. -> exit status (EXIT_STATUS documents them)."""
    debug = _wants_debug(argv)
    try:
        exps = validate_all(argv)
    except KeyboardInterrupt:
        print("interrupted before any run started", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as e:  # noqa: BLE001 - every failure ends in one line
        if debug:
            raise
        status, message = failure(e)
        print(f"error: {message}", file=sys.stderr)
        return status

    import hydra
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import OmegaConf

    statuses: list[int] = []

    @hydra.main(config_path=None, config_name="config", version_base=None)
    def hydra_entry(cfg) -> None:
        raw = OmegaConf.to_container(cfg, resolve=True)
        exp = experiment_from_config(raw, HydraConfig.get().runtime.choices["method"])
        try:
            run_experiment(exp)
        except Exception as e:  # noqa: BLE001 - one failed run must not cost a sweep its other runs
            if debug:
                raise
            status, message = failure(e, exp)
            print(f"error: {message}", file=sys.stderr)
            statuses.append(status)

    saved_argv = sys.argv
    sys.argv = [saved_argv[0]] + list(argv)  # hydra.main reads the command line from sys.argv
    try:
        hydra_entry()
    except KeyboardInterrupt:
        print("interrupted; rerun the same command to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        sys.argv = saved_argv
    if any(o in ("--cfg", "-c", "--help", "-h", "--hydra-help", "--info", "-i") for o in argv):
        return EXIT_OK  # Hydra printed what was asked and ran nothing
    # A launcher that runs jobs in other processes (joblib, submitit) reports no failure back
    # here: a job that did not finish every one of its seeds counts as a failed run.
    unfinished = [one for e in exps for one in e.seeds() if not (one.folder / "summary.json").exists()]
    if unfinished and not statuses:
        statuses.append(EXIT_RUN_FAILED)
    return max(statuses, default=EXIT_OK)
