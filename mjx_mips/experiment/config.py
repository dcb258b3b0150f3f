"""The configuration of a run: run settings, the MI estimator's and the method's, each defined once.

    RunSettings           this module: task, seed, batch, iterations, where results go, ...
    mjx_mips.mi.MISettings                the MI estimator (n_bins, miller_madow)
    <method>.Params       mjx_mips/methods/<method>.py: that method's own settings

Each is a frozen `Settings` dataclass whose fields carry their default, help and check, so a
constructed instance is a valid one. Hydra only composes: `register_hydra_configs` gives it the
dataclasses' defaults (the top level = RunSettings plus `mi`, and one `method` group option per
registered method), and `experiment_from_config` builds the typed, checked `Experiment` from what
Hydra composed. The command line therefore reads
    task=reach7 batch=4096 mi.n_bins=8 method=reward_em method.weights=reward
"""
from __future__ import annotations

import dataclasses
import pathlib
from typing import Any, Optional, Union

from mjx_mips.methods import Params, get_method, method_names
from mjx_mips.mi import MISettings
from mjx_mips.experiment.sinks import check_sink
from mjx_mips.rollout import PHYSICS
from mjx_mips.search import FIT_TARGETS
from mjx_mips.validation import (
    ConfigError,
    Settings,
    boolean,
    choice,
    integer,
    integer_or_auto,
    optional,
    setting,
)

DEFAULT_METHOD = "mi_em"  # the one home of the default method (the Hydra primary config reads it)
GPU_BATCH = 4096
CPU_BATCH = 256
SEED_LIMIT = 2**32  # jax.random.PRNGKey keeps 32 bits of a seed: larger ones would repeat others
BATCH_LIMIT = 2**24  # the MI histogram's float32 counts are exact up to 2^24 samples (mi.py)
BATCH_RANGE = (2, BATCH_LIMIT)  # batch= in [2, BATCH_LIMIT): a spread needs two samples
# physics=auto on a GPU: the physics measured faster for each task by its batch K (`python
# sweeps/bench.py --physics jax,warp`, one NVIDIA H200, 2026-12-21 and -25: results/benchmarks.json,
# results/perf-notes.md "MuJoCo Warp where it wins"), as (the largest K, its physics) in order;
# jax for a K past them, for a task not listed, and everywhere on the CPU, where MuJoCo Warp
# launches its kernels one by one. MJX's JAX implementation was faster on viapoint (its arm:
# every planar task without contacts) and reach7 at every K measured, and on hole_insert from
# 16384 worlds on (1.03x at 16384, 1.19x at 65536); MuJoCo Warp on hole_insert at K = 4096 (1.25x,
# issue 44's figure). The choice reads K, not the seeds' S x K worlds, so that a run's physics,
# part of its identity, does not change with how its seeds are grouped (n_seeds).
GPU_PHYSICS: dict[str, tuple[tuple[int, str], ...]] = {
    "viapoint": ((BATCH_LIMIT, "jax"),),
    "reach7": ((BATCH_LIMIT, "jax"),),
    "hole_insert": ((4096, "warp"), (BATCH_LIMIT, "jax")),
}
# JAX's share of the GPU's memory where MuJoCo Warp shares the card (its default, 75 %, left too
# little: hole_insert at K = 65536 stopped on "Failed to allocate 127138303 bytes on device
# 'cuda:0'" on an H200, and ran at 0.5). A user's own XLA_PYTHON_CLIENT_MEM_FRACTION is kept.
WARP_JAX_MEMORY_FRACTION = "0.5"


NAME_MAX = 255  # bytes of one file name on Linux's file systems (ext4, xfs, btrfs, tmpfs)


def _printable(name: str, value: str, what: str) -> None:
    if any(not c.isprintable() for c in value):
        raise ConfigError(name, value, f"must be {what} without control characters (newline, tab, ...)")
    if value != value.strip():
        raise ConfigError(name, value, f"must be {what} without spaces at its start or end")


def _non_empty_path(name: str, value: Any) -> str:
    if not isinstance(value, str) or not value.strip():
        raise ConfigError(name, value, "must be a non-empty path")
    _printable(name, value, "a path")
    return value


def _folder_name(name: str, value: Any) -> str:
    if not isinstance(value, str) or not value or "/" in value or value.startswith("."):
        raise ConfigError(name, value, "must be a plain folder name (no '/', not starting with '.')")
    _printable(name, value, "a folder name")
    if len(value.encode("utf-8", "surrogateescape")) > NAME_MAX:
        raise ConfigError(name, value, f"must be a folder name of at most {NAME_MAX} bytes "
                          f"(it has {len(value.encode('utf-8', 'surrogateescape'))})")
    return value


@dataclasses.dataclass(frozen=True)
class RunSettings(Settings):
    """What to run, how big, where results go. `batch` and `physics` "auto" are resolved by
    `resolve_batch` and `resolve_physics`."""

    task: str = setting("viapoint", "task name (tasks/README.md)")  # checked against the registry
    seed: int = setting(0, "random seed; iteration i uses fold_in(PRNGKey(seed), i)", integer(0, SEED_LIMIT))
    n_seeds: int = setting(1, "seeds seed .. seed + n_seeds - 1 as one vmapped program, each its own run folder", integer(1))
    batch: Union[int, str] = setting("auto", f"K rollouts per iteration; auto: {GPU_BATCH} on a GPU, {CPU_BATCH} on the CPU",
                                     integer_or_auto(*BATCH_RANGE))
    iterations: int = setting(100, "policy-search iterations", integer(1))
    fit_to: str = setting("desired", "trajectories the EM fits: desired (commanded) | executed (simulated)", choice(FIT_TARGETS))
    chunk: Optional[int] = setting(None, "simulate at most this many worlds at a time (bounds memory); null: all", optional(integer(1)))
    shard: bool = setting(False, "split the K rollouts over every visible device; batch must divide evenly", boolean)
    physics: str = setting("auto", "the simulation: jax (MJX's JAX implementation) | warp (MuJoCo Warp, one device; "
                           "pip install -e '.[warp]') | auto: on a GPU the faster for the task (GPU_PHYSICS), else jax",
                           choice(("auto",) + PHYSICS))
    out: str = setting("runs", "results root: runs go to <out>/<task>/<label>/seed<k>/", _non_empty_path)
    label: Optional[str] = setting(None, "run folder name instead of the method's (default: method + variant)", optional(_folder_name))
    overwrite: bool = setting(False, "redo a finished run / replace a run made with another configuration", boolean)
    checkpoint_every: int = setting(10, "iterations between atomic checkpoints", integer(1))
    keep_checkpoints: bool = setting(False, "also keep every checkpoint as <run>/checkpoints/it<iteration>.npz", boolean)
    progress: bool = setting(True, "progress line on stderr", boolean)
    log: str = setting("none", "metrics besides metrics.jsonl: none | tensorboard (<run>/tb/, experiment/sinks.py)", check_sink)  # sink (issue 20)
    debug: bool = setting(False, "show tracebacks instead of one-line errors", boolean)


# Settings that change how a run is executed or reported, not its results (chunking, sharding and
# vmapping seeds change float32 rounding at most), so a run may be resumed with other values.
NON_IDENTITY = frozenset({"out", "overwrite", "checkpoint_every", "keep_checkpoints", "progress", "debug", "label", "chunk", "shard", "n_seeds", "log"})


# Settings added after runs had been made without them, with the value those runs ran with: a run
# at that value keeps the identity it had before the setting existed, so its folder is resumed
# and skipped as before (and its checkpoints, which digest the identity, still verify).
LATER_DEFAULTS = {"physics": "jax"}


def identity_of(config: dict) -> dict:
    """The result-deciding part of a configuration as `Experiment.to_dict` writes it (a run
    folder's config.yaml adds the run's id, which is not a setting), LATER_DEFAULTS at their
    value left out."""
    return {k: v for k, v in config.items()
            if k not in NON_IDENTITY and k != "run_id" and not (k in LATER_DEFAULTS and v == LATER_DEFAULTS[k])}


def resolve_batch(batch: Union[int, str]) -> int:
    """batch "auto": GPU_BATCH on a GPU, CPU_BATCH elsewhere."""
    if batch != "auto":
        return batch
    import jax

    return GPU_BATCH if jax.default_backend() == "gpu" else CPU_BATCH


def gpu_physics(task: str, batch: int) -> str:
    """GPU_PHYSICS's physics for task at batch K ("jax" where it lists none)."""
    return next((physics for largest, physics in GPU_PHYSICS.get(task, ()) if batch <= largest), "jax")


def resolve_physics(physics: str, task: str, batch: int) -> str:
    """physics "auto": on a GPU, `gpu_physics(task, batch)` where MuJoCo Warp is installed, else
    "jax"."""
    if physics != "auto":
        return physics
    import jax

    from mjx_mips import warp_physics

    choice = gpu_physics(task, batch) if jax.default_backend() == "gpu" else "jax"
    return "jax" if choice == "warp" and warp_physics.missing() else choice


def may_use_warp(config: dict) -> bool:
    """Whether a composed configuration (a plain dict of run settings) will simulate with MuJoCo
    Warp if it runs on a GPU, read before JAX starts: physics=warp, or auto where GPU_PHYSICS
    gives warp for its task at its batch (GPU_BATCH for batch=auto)."""
    physics, batch = config.get("physics", "auto"), config.get("batch", "auto")
    if physics == "warp":
        return True
    if physics != "auto" or config.get("shard"):
        return False
    return isinstance(config.get("task"), str) and gpu_physics(config["task"], GPU_BATCH if batch == "auto" else batch) == "warp"


def leave_room_for_warp(configs: list[dict]) -> bool:
    """Before JAX starts its backend: where any of these configurations may use MuJoCo Warp
    (`may_use_warp`) and the user has not said otherwise, JAX's share of the GPU's memory
    (XLA_PYTHON_CLIENT_MEM_FRACTION, which it reads when it starts) is set to
    WARP_JAX_MEMORY_FRACTION, so that Warp's buffers fit beside JAX's pool. Harmless on a CPU,
    and too late once JAX has started (the first computation). -> whether it set it."""
    import os

    if "XLA_PYTHON_CLIENT_MEM_FRACTION" in os.environ or not any(may_use_warp(c) for c in configs):
        return False
    os.environ["XLA_PYTHON_CLIENT_MEM_FRACTION"] = WARP_JAX_MEMORY_FRACTION
    return True


@dataclasses.dataclass(frozen=True)
class Experiment:
    """A checked, resolved configuration: run settings (batch resolved), MI estimator, method."""

    run: RunSettings
    mi: MISettings
    method: str
    params: Params

    @property
    def label(self) -> str:
        """The run folder's name: `label` if set, else the method plus its non-default variants."""
        return self.run.label or self.method + self.params.variant_suffix()

    def to_dict(self) -> dict:
        """Everything, as plain data (config.yaml of a run folder)."""
        return dataclasses.asdict(self.run) | {"label": self.label, "mi": dataclasses.asdict(self.mi),
                                               "method": {"name": self.method} | dataclasses.asdict(self.params)}

    def identity(self) -> dict:
        """The values that decide a run's results: two runs agree on these or are different runs."""
        return identity_of(self.to_dict())

    @property
    def name(self) -> str:
        """The run's name, "<task>/<label>/seed<k>": its folder under `out`, and its tag in messages."""
        return f"{self.run.task}/{self.label}/seed{self.run.seed}"

    @property
    def folder(self) -> pathlib.Path:
        """The run's folder, <out>/<task>/<label>/seed<k>."""
        return pathlib.Path(self.run.out) / self.name

    def seeds(self) -> list["Experiment"]:
        """The one-seed experiments of this group: seeds seed .. seed + n_seeds - 1."""
        return [self.for_seed(s) for s in range(self.run.seed, self.run.seed + self.run.n_seeds)]

    def for_seed(self, seed: int) -> "Experiment":
        """The same experiment, one seed (a member of an n_seeds group)."""
        return dataclasses.replace(self, run=dataclasses.replace(self.run, seed=seed, n_seeds=1))


def _fields(cls) -> list[str]:
    return [f.name for f in dataclasses.fields(cls)]


def check_key(key: str, value: Any, methods: list[str]) -> None:
    """Raise ConfigError unless `key` ("batch", "mi.n_bins", "method", "method.epsilon") names a
    setting, of every method in `methods` for a "method." key. The one check of setting names:
    the command line's overrides and composed configurations (`experiment_from_config`) go through it."""
    top = _fields(RunSettings) + ["mi", "method"]
    head, _, rest = key.partition(".")
    if head not in top or (rest and head not in ("mi", "method")) or (not rest and head == "mi"):
        raise ConfigError(key, value, f"unknown key: allowed keys are {', '.join(top)}")
    if head == "mi" and rest not in _fields(MISettings):
        raise ConfigError(key, value, f"unknown key: mi keys are {', '.join(_fields(MISettings))}")
    if head == "method" and rest:
        for m in methods:
            known = _fields(get_method(m).Params)
            if rest not in known:
                raise ConfigError(key, value, f"unknown key for method {m}: its keys are {', '.join(known)}")


def _settings(cls, values: dict, prefix: str, method: str):
    """cls(**values) with ConfigErrors reported under prefix and unknown keys refused (a key
    that is not a name, such as train(params={1: 2})'s, too)."""
    for key in values:
        if not isinstance(key, str):
            raise ConfigError(f"{prefix}{key!r}", values[key], "a setting is named by a string (a key of its mapping)")
        check_key(prefix + key, values[key], [method])
    try:
        return cls(**values)
    except ConfigError as e:
        raise e.under(prefix) from None


def experiment_from_config(config: dict, method: str) -> Experiment:
    """The Experiment of a composed config (a plain dict: run settings, "mi", "method"), with
    `method` the chosen method. Raises ConfigError (one line) on any value not allowed."""
    from mjx_mips.tasks import get_task

    config = dict(config)
    cls = get_method(method)
    mi_values = config.pop("mi", {}) or {}
    method_values = config.pop("method", {}) or {}
    run = _settings(RunSettings, config, "", method)
    task = get_task(run.task)  # an unknown task: its one-line ConfigError
    if run.physics == "warp" and task.load_model() is None:
        raise ConfigError("physics", run.physics, f"task {run.task} has no physics model to simulate: physics=warp needs one "
                          "(physics=auto or jax runs it, its rollout its desired trajectory)")
    if run.seed + run.n_seeds > SEED_LIMIT:
        raise ConfigError("n_seeds", run.n_seeds, f"seed + n_seeds must stay below {SEED_LIMIT}")
    if run.physics == "warp" and run.shard:
        raise ConfigError("shard", run.shard, "physics=warp runs on one device: shard=true needs physics=jax")
    if run.physics == "auto" and run.shard:
        run = dataclasses.replace(run, physics="jax")  # the only physics that shards
    leave_room_for_warp([dataclasses.asdict(run)])  # before resolve_batch starts JAX (a multirun's jobs: cli.validate_all)
    batch = resolve_batch(run.batch)
    run = dataclasses.replace(run, batch=batch, physics=resolve_physics(run.physics, run.task, batch))
    mi = _settings(MISettings, mi_values, "mi.", method)
    try:
        mi.bins(run.batch)
    except ConfigError as e:
        raise (e.under("mi.") if e.key == "n_bins" else e) from None
    params = _settings(cls.Params, method_values, "method.", method)
    return Experiment(run, mi, method, params)


def experiment_from_saved(config: dict) -> Experiment:
    """The Experiment a run folder's config.yaml (`Experiment.to_dict`, plus its run_id) was
    written from. Raises ConfigError where a value is no longer allowed."""
    # A setting added later, absent from an older config.yaml, has the value that run ran with
    # (not its default now: physics=auto may resolve to warp on a GPU).
    config = LATER_DEFAULTS | {k: v for k, v in config.items() if k != "run_id"}
    for section in ("mi", "method"):
        if not isinstance(config.get(section) or {}, dict):
            raise ConfigError(section, config[section], "must be a mapping of its settings")
    method = dict(config.get("method") or {})
    name = method.pop("name", None)
    if name is None:
        raise ConfigError("method", None, "the saved configuration names no method")
    label = config.pop("label", None)
    exp = experiment_from_config(config | {"method": method}, name)
    return dataclasses.replace(exp, run=dataclasses.replace(exp.run, label=label if label != exp.label else exp.run.label))


def default_config() -> dict:
    """The defaults of every setting, as Hydra composes them (method options in their group)."""
    return {f.name: f.default for f in dataclasses.fields(RunSettings)} | {"mi": dataclasses.asdict(MISettings())}


# Hydra's side of the run: no logging files, no working-directory change, and the sweep's record
# (multirun.yaml) in the results root (the command line passes the folder it chose: the first
# job's out=, see cli.sweep_folder).
HYDRA_SETTINGS = {"run": {"dir": "."}, "sweep": {"dir": "${out}", "subdir": "."}, "output_subdir": None, "job": {"chdir": False}}


def register_hydra_configs(sweep_dir: str | None = None) -> None:
    """Give Hydra's ConfigStore every configuration it composes: the primary config "config"
    (defaults list: the settings' schema, the default method, Hydra's logging left alone), "schema" (the
    top level: RunSettings and `mi`) and the group "method" (one option per registered method).
    sweep_dir: the folder of a multirun's record (default: the out= of the configuration)."""
    from hydra.core.config_store import ConfigStore

    cs = ConfigStore.instance()
    cs.store(name="schema", node=default_config())
    for name in method_names():
        cls = get_method(name)
        cs.store(group="method", name=name, node=dataclasses.asdict(cls.Params()))
    # Logging "none" (root: null) makes Hydra skip logging.config.dictConfig altogether. Its
    # "disabled" option would run it: that closes every handler already installed (absl's, the
    # caller's, pytest's capture streams) and disables every existing logger (JAX's warnings) for
    # the rest of the process, which an in-process cli.main must not do.
    defaults = ["schema", {"method": DEFAULT_METHOD}, "_self_",
                {"override hydra/job_logging": "none"}, {"override hydra/hydra_logging": "none"}]
    hydra_settings = HYDRA_SETTINGS
    if sweep_dir is not None:  # a path, not an interpolation
        hydra_settings = HYDRA_SETTINGS | {"sweep": HYDRA_SETTINGS["sweep"] | {"dir": sweep_dir.replace("${", "\\${")}}
    cs.store(name="config", node={"defaults": defaults, "hydra": hydra_settings})
