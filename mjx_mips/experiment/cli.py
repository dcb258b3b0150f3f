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

Of Hydra's own settings the command line may pick a launcher and set its options
(`hydra/launcher=joblib hydra.launcher.n_jobs=4`, `hydra/launcher=submitit_slurm
hydra.launcher.gpus_per_node=1`: docs/cluster.md) and the sweep's folder (`hydra.sweep.dir=`);
anything else of Hydra's (its sweeper, config files, working directory) would run other jobs
than the ones checked, and is refused. Each job reports its exit status back to this process (a
file per job, which also works from a launcher's worker processes; a Submitit job's in the
sweep's folder, which a cluster's nodes share, with its one line, since its stderr is its log),
a worker process this one started, directly or through Submitit's controller, stops when this
process dies, and a SIGTERM is handled as Ctrl-C is.
"""
from __future__ import annotations

import errno
import itertools
import os
import pathlib
import shutil
import sys
import tempfile

from mjx_mips.experiment import interrupts, timeline
from mjx_mips.experiment.config import (NAME_MAX, DEFAULT_METHOD, Experiment, check_key, experiment_from_config,
                                        leave_room_for_warp, register_hydra_configs)
from mjx_mips.experiment.packed import archive_of, unpack_line
from mjx_mips.experiment.runner import RunError, check_folders, execute
from mjx_mips.experiment.store import RunFolder, Unwritable, enclosing_run
from mjx_mips.validation import ConfigError

# Exit statuses of sweeps/run.py (a multirun exits with the largest of its runs').
EXIT_STATUS = {
    0: "every run finished (or had finished already)",
    1: "an unexpected error (a bug: debug=true shows the traceback)",
    2: "bad input: a setting, an override, a flag, out= or label=, or a run folder holding another configuration; nothing ran",
    3: "a run failed: every rollout diverged or the search distribution became non-finite (the others ran)",
    4: "a run folder is being written by another process",
    5: "a run folder is damaged or inconsistent (nothing was deleted; overwrite=true starts it again)",
    6: "out of resources: a file could not be written (disk full; a read-only out= with a run left to do) or the device ran out of memory",
    130: "interrupted (Ctrl-C or SIGTERM); rerun the same command to resume",
}
EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT, EXIT_RUN_FAILED, EXIT_RESOURCES, EXIT_INTERRUPTED = 0, 1, 2, 3, 6, 130


# Hydra's command-line flags that take a value (the next word, or after "="), those that take
# none, and those this command refuses: it has one configuration, built in, and no config files.
_FLAGS_WITH_VALUE = {"--cfg", "-c", "--package", "-p", "--config-name", "-cn", "--config-path", "-cp",
                     "--config-dir", "-cd", "--experimental-rerun", "--shell-completion", "-sc"}
_FLAGS = {"-m", "--multirun", "-r", "--run", "--help", "-h", "--hydra-help", "--version", "--resolve", "--info", "-i"}
_INFO_VALUES = {"all", "config", "defaults", "defaults-tree", "plugins", "searchpath"}  # --info's optional value
_REFUSED_FLAGS = {"--config-name", "-cn", "--config-path", "-cp", "--config-dir", "-cd", "--experimental-rerun"}


def override_words(argv: list[str]) -> list[str]:
    """The overrides of a command line: every word but Hydra's flags and their values."""
    words, skip = [], False
    for i, a in enumerate(argv):
        if skip:
            skip = False
        elif a.startswith("-"):
            skip = a in _FLAGS_WITH_VALUE or (a in ("--info", "-i") and i + 1 < len(argv) and argv[i + 1] in _INFO_VALUES)
        else:
            words.append(a)
    return words


def hydra_argv(argv: list[str]) -> list[str]:
    """argv with Hydra's flags (and their values) first: its parser takes no flag between overrides."""
    words = override_words(argv)
    rest = list(argv)
    for w in words:
        rest.remove(w)
    return rest + words


def check_flags(argv: list[str]) -> None:
    """Only Hydra's flags that run or print this command's one configuration. Raises ConfigError."""
    for a in argv:
        if not a.startswith("-"):
            continue
        flag = a.partition("=")[0]
        if flag in _REFUSED_FLAGS:
            raise ConfigError("flag", a, "this command has one built-in configuration and no config files: "
                              "give settings as key=value (python sweeps/run.py --cfg job lists them)")
        if flag not in _FLAGS_WITH_VALUE | _FLAGS:
            raise ConfigError("flag", a, "unknown flag: allowed are -m (--multirun), --cfg job|hydra|all, --resolve, "
                              "--package, --info, --help, --hydra-help, --version, --shell-completion")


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


def _is_hydra(o) -> bool:
    return o.get_key_element().lstrip("+~").startswith("hydra")


def job_overrides(parsed) -> list[list[str]]:
    """Every job of a (multi)run, as Hydra's basic sweeper expands it: the cartesian product of
    each key's values, keys in the order given, the first key outermost. -> one override list each."""
    lists = [[f"{o.get_key_element()}={v}" for v in _values(o)] for o in parsed if not _is_hydra(o)]
    return [list(job) for job in itertools.product(*lists)] or [[]]


def hydra_overrides(parsed) -> list[str]:
    """The command line's overrides of Hydra's own settings (launcher, sweep folder), as typed."""
    return [o.input_line for o in parsed if _is_hydra(o)]


# The launchers' numeric options and the least value each allows (Hydra types them, but takes
# timeout_min=-1, which Submitit then kills the job for, told to rerun, which cannot succeed).
# joblib's n_jobs takes any integer but 0 (-1: every core).
LAUNCHER_LEAST = {"timeout_min": 1, "cpus_per_task": 1, "gpus_per_node": 0, "tasks_per_node": 1, "mem_gb": 1, "nodes": 1,
                  "cpus_per_gpu": 1, "gpus_per_task": 1, "signal_delay_s": 0, "max_num_timeout": 0, "array_parallelism": 1,
                  "verbose": 0}


def check_launcher(options: dict) -> None:
    """The launcher's options (hydra.launcher as composed): each numeric one within
    LAUNCHER_LEAST, n_jobs not 0, a timeout a positive number. Raises ConfigError."""
    from mjx_mips.validation import integer, number

    for key, value in options.items():
        name = f"hydra.launcher.{key}"
        if value is None:
            continue
        if key in LAUNCHER_LEAST:
            integer(LAUNCHER_LEAST[key])(name, value)
        elif key == "n_jobs" and integer()(name, value) == 0:
            raise ConfigError(name, value, "must be a number of parallel jobs >= 1, or -1 for one per core")
        elif key == "timeout":
            number(positive=True)(name, value)


def compose_job(overrides: list[str]) -> tuple[dict, str]:
    """The composed config of one job as a plain dict, and its method (the launcher's options
    checked: `check_launcher`). Raises ConfigError."""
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
    check_launcher((raw.pop("hydra", None) or {}).get("launcher") or {})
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
            if not (key in ("hydra/launcher", "hydra.sweep.dir") or key.startswith("hydra.launcher.")):
                raise ConfigError(key, _shown(o), "of Hydra's settings only hydra/launcher=<name>, hydra.launcher.<option>= "
                                  "and hydra.sweep.dir= may be given; a sweep is key=a,b,c with -m")
            if o.is_sweep_override():
                raise ConfigError(key, _shown(o), "Hydra's settings take one value, not a sweep")
            continue
        if o.is_sweep_override() and not multirun:
            raise ConfigError(key, _shown(o), "several values are a sweep: add -m to run each")
        check_key(key, _shown(o), methods)




def _existing(path: pathlib.Path, out: str) -> pathlib.Path:
    """The nearest folder of path (itself or an ancestor) that exists. Raises ConfigError where
    the path runs into a dangling or looping symbolic link, or a file."""
    probe = path
    while not os.path.exists(probe):  # False for a name too long too: check_lengths names it
        if os.path.islink(probe):
            try:
                os.stat(probe)
            except OSError as e:
                if e.errno == errno.ELOOP:
                    raise ConfigError("out", out, f"{probe} is a symbolic link that loops") from None
            raise ConfigError("out", out, f"{probe} is a symbolic link to {os.readlink(probe)}, which does not exist")
        probe = probe.parent
    if not os.path.isdir(probe):
        raise ConfigError("out", out, f"{probe} is a file, not a folder")
    return probe


def check_out(out: str) -> None:
    """out= is, or can be made as, a folder: no dangling or looping link on its way, not a file,
    not a packed root (its runs are in an archive: a run would start afresh beside them), and
    neither a run's folder nor inside one (through links too: a run would be written into
    another). Raises ConfigError."""
    path = pathlib.Path(os.path.abspath(out))
    _existing(path, out)
    archive = archive_of(path)
    if archive is not None:
        raise ConfigError("out", out, f"{path} is packed in {archive}, which is read, never written: unpack it "
                          f"({unpack_line(archive)}) to add runs to it, or choose another out=")
    folder = enclosing_run(path)
    if folder is not None:
        where = str(folder) if pathlib.Path(os.path.realpath(path)) == path else f"{folder} (where {path} leads)"
        raise ConfigError("out", out, f"{where} is a run's folder: out= must be a results root, not a run or inside one")


def _longest_paths(exp: Experiment) -> list[str]:
    """The longest paths a run folder's writer makes: a temp file in the staging folder, the owner's temp file."""
    folder = pathlib.Path(os.path.abspath(exp.folder))
    tmp = ".checkpoint.npz.tmp" + "9" * 10  # a pid: Linux allows at most 2^22 (7 digits); 10 leave room
    return [str(folder.with_name(folder.name + ".partial") / tmp), str(folder.parent / f".{folder.name}.owner.tmp{'9' * 10}")]


def check_lengths(exp: Experiment) -> None:
    """Every name and path exp's run folder needs fits the file system's limits. Raises ConfigError."""
    probe = _existing(pathlib.Path(os.path.abspath(exp.folder)), exp.run.out)
    try:
        name_max, path_max = os.pathconf(probe, "PC_NAME_MAX"), os.pathconf(probe, "PC_PATH_MAX")
    except (OSError, ValueError):
        name_max, path_max = NAME_MAX, 4096
    for path in _longest_paths(exp):
        size = len(os.fsencode(path))
        if size >= path_max:
            raise ConfigError("out", exp.run.out, f"the run folder {exp.folder}'s files would have paths of {size} bytes; "
                              f"this file system allows {path_max - 1}: choose a shorter out= or label=")
        for part in pathlib.Path(path).parts:
            if len(os.fsencode(part)) > name_max:
                key = "label" if part == exp.label else "out"
                raise ConfigError(key, exp.run.label if key == "label" else exp.run.out,
                                  f"the name {part[:40]}... has {len(os.fsencode(part))} bytes; this file system allows {name_max}")


def check_writable(exps: list[Experiment]) -> None:
    """Each run folder that has work to do can be written. A finished run on a read-only file system
    is still skipped. Raises Unwritable (exit status 6)."""
    for exp in exps:
        for one in exp.seeds():
            probe = _existing(pathlib.Path(os.path.abspath(one.folder)), one.run.out)
            if os.access(probe, os.W_OK | os.X_OK) or RunFolder(one).mode() == "skip":
                continue
            raise Unwritable(f"[{one.name}] cannot write {probe} (read-only or not permitted); "
                             "finished runs there are skipped, this one is not finished")


def is_multirun(argv: list[str]) -> bool:
    return any(a in ("-m", "--multirun") for a in argv)


def validate_all(argv: list[str]) -> list[Experiment]:
    """Check every job of the command line and its run folders before any job runs."""
    register_hydra_configs()
    check_flags(argv)
    parsed = parse_overrides(argv)
    check_keys(parsed, is_multirun(argv))
    hydra_words = hydra_overrides(parsed)
    if hydra_words:
        compose_job(hydra_words)  # a launcher that is not installed, an option it lacks: named alone
    composed = [compose_job(job + hydra_words) for job in job_overrides(parsed)]
    leave_room_for_warp([config for config, _ in composed])  # every job's, before the first one's settings start JAX
    exps = [experiment_from_config(*job) for job in composed]
    for out in dict.fromkeys(e.run.out for e in exps):
        check_out(out)
    for exp in exps:
        check_lengths(exp)
    check_folders(exps)
    check_writable(exps)
    return exps


def sweep_folder(exps: list[Experiment]) -> tuple[str, bool]:
    """Where Hydra's sweeper writes its record of a multirun (multirun.yaml): the first job's out=
    that can be written (never the working directory's runs/ when out= itself is swept), else a
    temporary folder. -> (folder, whether it is temporary)."""
    for out in dict.fromkeys(e.run.out for e in exps):
        probe = _existing(pathlib.Path(os.path.abspath(out)), out)
        if os.access(probe, os.W_OK | os.X_OK):
            return os.path.abspath(out), False
    return tempfile.mkdtemp(prefix="mjx_mips-sweep-"), True


def _report(folder: str, num: int, status: int, line: str = "") -> None:
    """A job's exit status, for the process that launched it (the job may run in another process),
    and its one line where the job's stderr is not the launcher's (a Submitit job's goes to its log)."""
    try:
        pathlib.Path(folder, f"{num}.status").write_text(f"{status}\n{line}")
    except OSError:
        pass  # a launcher on other hosts, its folder not shared: main() falls back on the run folders


def _reported(folder: str) -> dict[int, tuple[int, str]]:
    """{job: (status, its line or "")} of the jobs that reported."""
    out = {}
    for f in pathlib.Path(folder).glob("*.status"):
        try:
            status, _, line = f.read_text().partition("\n")
            out[int(f.stem)] = (int(status), line.strip())
        except (OSError, ValueError):
            pass
    return out


SUBMITIT = "submitit_"  # the prefix of the Submitit launchers' names (submitit_local, submitit_slurm)


def _launcher_name(argv: list[str]) -> str:
    """The launcher the command line picks (hydra/launcher=<name>), "" for Hydra's basic one."""
    return next((w.partition("=")[2] for w in override_words(argv) if w.partition("=")[0] == "hydra/launcher"), "")


def _in_submitit_job() -> bool:
    """This process runs a job Submitit started (locally or on a cluster's node): its stderr is
    the job's log, and a job that raises is a traceback in the launcher."""
    return bool(os.environ.get("SUBMITIT_EXECUTOR"))


def _job_log() -> str:
    """Where this Submitit job's stderr goes (its log), for the line its launcher prints; "" if unknown."""
    try:
        import submitit

        return str(submitit.JobEnvironment().paths.stderr)
    except Exception:  # noqa: BLE001 - a line without the log's name is still the line
        return ""


def _group_name(exp: Experiment) -> str:
    """<task>/<label>/seed<k>, or seed<k>..<k + n - 1> for the seeds of one program."""
    last = exp.run.seed + exp.run.n_seeds - 1
    return exp.name if last == exp.run.seed else f"{exp.name}..{last}"


def _relayed(line: str) -> str:
    """A Submitit job's line as its launcher prints it: the job's log named (its stderr went there)."""
    log = _job_log()
    return f"{line} (its log: {log})" if log else line


def _ancestors() -> list[int]:
    """The pids of this process's parent, its parent's, ... (from /proc; the parent alone elsewhere)."""
    out, pid = [os.getppid()], os.getppid()
    while pid > 1:
        try:
            stat = pathlib.Path(f"/proc/{pid}/stat").read_text()
        except OSError:
            break
        pid = int(stat.rpartition(")")[2].split()[1])  # the field after the state, past the command's parentheses
        out.append(pid)
    return out


def this_process() -> tuple[str, int]:
    """(host, pid): a process named so that a job on another host (a cluster's node) never takes
    a process of its own host that has the launcher's pid for the launcher."""
    import socket

    return socket.gethostname(), os.getpid()


def _launched_by(launcher: tuple[str, int]) -> bool:
    """Whether the process `launcher` (host, pid) started this one, directly (joblib's workers) or
    through another (Submitit's local jobs run under a controller process), and is still alive."""
    host, pid = launcher
    return host == this_process()[0] and pid in _ancestors()


_FOLLOWING: list[tuple[str, int]] = []


def _follow_parent(parent: tuple[str, int]) -> None:
    """In a launcher's worker process: Ctrl-C and SIGTERM stop the job as they stop a run, and,
    where the process that launched it is among its ancestors (joblib's workers, Submitit's local
    jobs), the worker stops (SIGTERM to itself) when that process dies, even by SIGKILL. A job
    the launcher did not start on this host (Submitit on a cluster's node) is stopped by its
    scheduler's signals alone: its SIGTERM is a clean stop too."""
    if _FOLLOWING:
        return
    _FOLLOWING.append(parent)
    import signal
    import threading
    import time

    try:
        interrupts.install()
    except ValueError:  # not the worker's main thread: its own handling stays
        pass

    if not _launched_by(parent):
        return

    def watch() -> None:
        while _launched_by(parent):
            time.sleep(0.2)
        os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=watch, name="mjx_mips-follow-parent", daemon=True).start()


def _wants_debug(argv: list[str]) -> bool:
    try:
        parsed = parse_overrides(argv)
    except ConfigError:
        return False
    return any(o.get_key_element() == "debug" and o.value() is True for o in parsed)


def run_experiment(exp: Experiment) -> list[dict]:
    """Build the task, method and search of exp and run it. -> the seeds' summaries."""
    from mjx_mips.experiment.train import search_of
    from mjx_mips.tasks import get_task

    try:
        task = get_task(exp.run.task)
        # Built now, so that an MJCF error is a one-line ConfigError before any folder is touched
        make = lambda n: search_of(exp, task, n_seeds=n)  # noqa: E731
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
    if type(e).__name__ == "UncompletedJobError" and type(e).__module__.startswith("submitit"):
        # raised by Submitit's handler of the signal a scheduler sends before a job's time limit
        return EXIT_INTERRUPTED, (f"{where}stopped by its scheduler (the job's time limit, hydra.launcher.timeout_min, "
                                  "or a preemption); rerun the same command to resume")
    if "RESOURCE_EXHAUSTED" in first or "out of memory" in first.lower():
        batch = exp.run.batch if exp is not None else "?"
        return EXIT_RESOURCES, (f"{where}out of device memory at batch={batch}: set chunk= (e.g. chunk=1024) to simulate "
                                "fewer worlds at a time, or a smaller batch=")
    return EXIT_INTERNAL, f"{where}unexpected {type(e).__name__}: {first} (debug=true shows the traceback)"


INTERRUPTED = "interrupted; rerun the same command to resume"


def main(argv: list[str]) -> int:
    """Validate, then run every job through Hydra. -> exit status (EXIT_STATUS documents them)."""
    timeline.mark("cli")
    debug = _wants_debug(argv)
    try:
        exps = validate_all(argv)
        interrupts.check()
    except KeyboardInterrupt:
        print("interrupted before any run started", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as e:  # noqa: BLE001 - every failure ends in one line
        if interrupts.interrupted():  # e.g. an ImportError a library made of the KeyboardInterrupt
            print("interrupted before any run started", file=sys.stderr)
            return EXIT_INTERRUPTED
        if debug:
            raise
        status, message = failure(e)
        print(f"error: {message}", file=sys.stderr)
        return status

    try:
        import hydra
        from hydra.core.hydra_config import HydraConfig
        from omegaconf import OmegaConf

        sweep_dir, temporary = sweep_folder(exps) if is_multirun(argv) else (None, False)
        register_hydra_configs(sweep_dir)
        reports = job_reports_folder(sweep_dir if _launcher_name(argv).startswith(SUBMITIT) and not temporary else None)
    except KeyboardInterrupt:
        print("interrupted before any run started", file=sys.stderr)
        return EXIT_INTERRUPTED
    launcher, statuses = this_process(), []

    @hydra.main(config_path=None, config_name="config", version_base=None)
    def hydra_entry(cfg) -> None:
        worker, submitit = this_process() != launcher, _in_submitit_job()
        if worker:
            _follow_parent(launcher)
        num = HydraConfig.get().job.get("num") or 0
        raw = OmegaConf.to_container(cfg, resolve=True)
        exp = experiment_from_config(raw, HydraConfig.get().runtime.choices["method"])
        status = EXIT_OK
        try:
            interrupts.check()
            run_experiment(exp)
        except KeyboardInterrupt:
            _report(reports, num, EXIT_INTERRUPTED, _relayed(f"[{exp.name}] {INTERRUPTED}") if submitit else "")
            if worker and not _launched_by(launcher) and not submitit:  # the launching process is gone: nobody to tell
                print(f"[{exp.name}] {INTERRUPTED}", file=sys.stderr)
                os._exit(EXIT_INTERRUPTED)
            if submitit:  # reported; a job that raised would be a traceback in its launcher
                print(f"[{exp.name}] {INTERRUPTED}", file=sys.stderr)
                return
            raise
        except Exception as e:  # noqa: BLE001 - one failed run must not cost a sweep its other runs
            if interrupts.interrupted():  # the error came of the interrupt
                _report(reports, num, EXIT_INTERRUPTED, _relayed(f"[{exp.name}] {INTERRUPTED}") if submitit else "")
                if submitit:
                    print(f"[{exp.name}] {INTERRUPTED}", file=sys.stderr)
                    return
                raise KeyboardInterrupt from None
            status, message = failure(e, exp)
            _report(reports, num, status, _relayed(f"error: {message}") if submitit else "")
            if debug:
                raise
            print(f"error: {message}", file=sys.stderr)
            statuses.append(status)
            return
        statuses.append(status)
        _report(reports, num, status, _relayed(f"[{_group_name(exp)}] done") if submitit else "")

    saved_argv, saved_full_error = sys.argv, os.environ.get("HYDRA_FULL_ERROR")
    sys.argv = [saved_argv[0]] + hydra_argv(argv)  # hydra.main reads the command line from sys.argv
    # A launcher's own error (a job that ended without a result: killed) raised to here, not
    # printed by Hydra as a traceback: it is one line, and the jobs that reported still count.
    os.environ["HYDRA_FULL_ERROR"] = "1"
    launcher_error = None
    try:
        try:
            hydra_entry()
        except Exception as e:  # noqa: BLE001 - the launcher's failure, said in one line below
            if interrupts.interrupted() or debug:
                raise
            launcher_error = e
        interrupts.check()
        reported = _reported(reports)
    except KeyboardInterrupt:
        print(INTERRUPTED, file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        sys.argv = saved_argv
        if saved_full_error is None:
            os.environ.pop("HYDRA_FULL_ERROR", None)
        else:
            os.environ["HYDRA_FULL_ERROR"] = saved_full_error
        shutil.rmtree(reports, ignore_errors=True)
        if sweep_dir is not None and _launcher_name(argv).startswith(SUBMITIT):
            _remove_empty(pathlib.Path(sweep_dir) / ".submitit" / "%j")  # the plugin's folder template, made literally
        if temporary:
            shutil.rmtree(sweep_dir, ignore_errors=True)
    if any(o in ("--cfg", "-c", "--help", "-h", "--hydra-help", "--info", "-i") for o in argv):
        return EXIT_OK  # Hydra printed what was asked and ran nothing
    for num in sorted(reported):  # the lines of jobs whose stderr was not this terminal (Submitit's go to their logs)
        if reported[num][1]:
            print(reported[num][1], file=sys.stderr)
    # Each job reported its status (statuses: the jobs run in this process; reported: every job,
    # wherever it ran). One that did not (its worker was killed, or it ran on another host) and
    # left a seed unfinished counts as a failed run.
    for num, exp in enumerate(exps):
        if num not in reported and any(not (one.folder / "summary.json").exists() for one in exp.seeds()):
            if launcher_error is not None:
                print(f"error: [{exp.name}] its job ended without a result ({_first_line(launcher_error)}); "
                      "rerun the same command to resume", file=sys.stderr)
            statuses.append(EXIT_RUN_FAILED)
    if launcher_error is not None and not statuses and not reported:
        print(f"error: the launcher failed ({_first_line(launcher_error)})", file=sys.stderr)
        statuses.append(EXIT_INTERNAL)
    return max([*statuses, *(s for s, _ in reported.values())], default=EXIT_OK)


def _remove_empty(folder: pathlib.Path) -> None:
    try:
        folder.rmdir()  # only if empty
    except OSError:
        pass


def _first_line(e: BaseException) -> str:
    first = str(e).splitlines()[0] if str(e) else ""
    return f"{type(e).__name__}: {first}" if first else type(e).__name__


def job_reports_folder(sweep_dir: str | None) -> str:
    """Where the jobs write their statuses: a temporary folder of this host, or, for a launcher
    whose jobs may run on other hosts (Submitit), one inside the sweep's folder (the first out=,
    which a cluster's nodes share), <sweep>/.submitit/mjx_mips-statuses-*, removed at the end."""
    if sweep_dir is None:
        return tempfile.mkdtemp(prefix="mjx_mips-jobs-")
    where = pathlib.Path(sweep_dir) / ".submitit"
    where.mkdir(parents=True, exist_ok=True)
    return tempfile.mkdtemp(prefix="mjx_mips-statuses-", dir=where)
