"""Turn benchmark records (sweeps/bench.py's benchmarks.json) into results/benchmarks.md and a
log-log plot of MJX steps/s against K with the mujoco.rollout line.

    python sweeps/bench_report.py --json results/benchmarks.json --out results

Writes <out>/benchmarks.png and <out>/benchmarks.md, each renamed into place whole, and prints
the report. Exit status: 0 written, 2 bad input (--json missing or not a list of records, --extra
unreadable), 6 --out cannot be written (a file, not a folder; read-only), 130 interrupted (Ctrl-C
or SIGTERM, at any instant: one line). `read_records` and `add_records` are how sweeps/bench.py
and sweeps/bench_default_run.py read and extend benchmarks.json.
"""
from __future__ import annotations

from mjx_mips.experiment import interrupts  # the standard library only


import argparse
import json
import pathlib
import sys
from collections import defaultdict

from mjx_mips.commands.common import BAD_INPUT, CANNOT_WRITE, Refused, fail


def read_records(path: pathlib.Path) -> list[dict]:
    """The records of a benchmarks.json ([] where there is none yet). Raises Refused (one line,
    status 2) for a file that is not a JSON list."""
    try:
        recs = json.loads(path.read_text()) if path.exists() else []
    except (OSError, ValueError) as e:  # UnicodeDecodeError and json's errors are ValueErrors
        raise Refused(f"{path} cannot be read as JSON records: {str(e).splitlines()[0] if str(e) else type(e).__name__}", BAD_INPUT) from None
    if not isinstance(recs, list):
        raise Refused(f"{path} is not a JSON list of records", BAD_INPUT)
    return recs


def add_records(path: pathlib.Path, records: list[dict]) -> None:
    """benchmarks.json's records and then these, the file renamed into place whole (a kill leaves
    the old list or the new one). Raises Refused (a file that is not a JSON list: 2), OSError."""
    from mjx_mips.experiment.store import atomic_write

    atomic_write(path, (json.dumps(read_records(path) + records, indent=1) + "\n").encode())


def _g(x, fmt=".3g") -> str:
    return "-" if x is None else format(x, fmt)


def rollout_table(recs: list[dict]) -> str:
    lines = [
        "| task | K | T x substeps | MJX steps/s | compile s | rollout ms | mujoco.rollout steps/s (host threads, K) | ratio | peak GiB |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    cpu = {r["task"]: r for r in recs if r["impl"].startswith("mujoco.rollout")}
    for r in sorted((r for r in recs if r["impl"] == "mjx"), key=lambda r: (r["task"], r["K"])):
        c = cpu.get(r["task"])
        cpu_cell = f"{_g(c['steps_per_s'])} ({c['impl'].split('(')[1].rstrip(')')}, K={c['K']})" if c else "-"
        peak = r.get("peak_bytes")
        lines.append(
            f"| {r['task']} | {r['K']} | {r['T'] - 1} x {r.get('substeps', '?')} | {_g(r['steps_per_s'])} | "
            f"{_g(r['compile_s'], '.1f')} | {_g(r.get('rollout_ms'), '.1f')} | {cpu_cell} | {_g(r['ratio'], '.1f')} | "
            f"{_g(peak / 2**30 if peak else None, '.2f')} |"
        )
    return "\n".join(lines) + "\n"


def iteration_table(recs: list[dict]) -> str:
    lines = ["| task | K | method | iteration ms (as the runner runs it) | rollout phase ms (K + 1 rows) | update phase ms | "
             "compile s | one fused program: ms | its compile s |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in recs:
        if r["impl"].startswith("iteration"):
            p = r.get("phases_ms", {})
            lines.append(
                f"| {r['task']} | {r['K']} | {r['impl'][11:-1]} | {_g(r['iteration_ms'], '.2f')} | {_g(p.get('rollout_ms'), '.2f')} | "
                f"{_g(p.get('update_ms'), '.2f')} | {_g(r.get('compile_s'), '.1f')} | {_g(r.get('fused_iteration_ms'), '.2f')} | "
                f"{_g(r.get('fused_compile_s'), '.1f')} |"
            )
    return "\n".join(lines) + "\n"


def em_table(recs: list[dict]) -> str:
    lines = ["| task | K | T | em_step ms (trajectory) | em_step ms (weighted) | NumPy float64 ms (printed eqs) | speed-up | rel. error of mu_w |",
             "|---|---|---|---|---|---|---|---|"]
    for r in recs:
        if r["impl"] == "em_step":
            lines.append(
                f"| {r['task']} | {r['K']} | {r['T']} | {_g(r['em_ms']['trajectory'], '.2f')} | {_g(r['em_ms']['weighted'], '.2f')} | "
                f"{_g(r['numpy_float64_ms'], '.1f')} | {_g(r['ratio'], '.3g')}x | {_g(r['mu_rel_err_vs_numpy'], '.1e')} |"
            )
    return "\n".join(lines) + "\n"


def default_run_table(recs: list[dict]) -> str:
    lines = ["| command | cache | wall s (start-up included) | compile s | iterations s | median ms / iteration |",
             "|---|---|---|---|---|---|"]
    for r in recs:
        if r["impl"].startswith("default run"):
            lines.append(f"| `{r['command']}` | {r['impl'].split(', ')[1]} | {_g(r['wall_s'], '.1f')} | {_g(r['compile_s'], '.1f')} | "
                         f"{_g(r['loop_s'], '.1f')} | {_g(r['median_iteration_ms'], '.1f')} |")
    return "\n".join(lines) + "\n"


# The performance targets (one H100): (what, task, how to read it off the records, target, unit).
def _mjx(recs, task, K=65536):
    return next((r for r in recs if r["impl"] == "mjx" and r["task"] == task and r["K"] == K), None)


def _iteration(recs, task, K=4096):
    return next((r for r in recs if r["impl"].startswith("iteration") and r["task"] == task and r["K"] == K), None)


def _default(recs, which):
    return next((r for r in recs if r["impl"] == f"default run, {which} cache"), None)


TARGETS = (
    ("reach7 physics steps/s, K = 65536", lambda R: (_mjx(R, "reach7") or {}).get("steps_per_s"), ">= 2.5e8", ".3g"),
    ("reach7 vs mujoco.rollout on all host threads", lambda R: (_mjx(R, "reach7") or {}).get("ratio"), ">= 100x", ".1f"),
    ("planar 5-link (viapoint) physics steps/s, K = 65536", lambda R: (_mjx(R, "viapoint") or {}).get("steps_per_s"), ">= 4e8", ".3g"),
    ("hole vs mujoco.rollout on all host threads", lambda R: (_mjx(R, "hole") or {}).get("ratio"), ">= 10x", ".1f"),
    ("one iteration, reach7, K = 4096 (ms)", lambda R: (_iteration(R, "reach7") or {}).get("iteration_ms"), "<= 15", ".1f"),
    ("one iteration, viapoint, K = 4096 (ms)", lambda R: (_iteration(R, "viapoint") or {}).get("iteration_ms"), "<= 15", ".1f"),
    ("default run, cold cache, start to exit (s)", lambda R: (_default(R, "cold") or {}).get("wall_s"), "<= 20", ".1f"),
    ("default run, warm cache, start to exit (s)", lambda R: (_default(R, "warm") or {}).get("wall_s"), "<= 10", ".1f"),
)


def targets_table(recs: list[dict]) -> str:
    lines = ["| target | goal | measured |", "|---|---|---|"]
    for what, read, goal, fmt in TARGETS:
        v = read(recs)
        lines.append(f"| {what} | {goal} | {'not measured' if v is None else format(v, fmt)} |")
    return "\n".join(lines) + "\n"


def _section(title: str, table: str) -> str:
    """A section of the report, or one line saying the records hold none of it."""
    if table.count("\n") <= 2:  # the header rows only
        return f"\n## {title}\n\nNot measured in these records.\n"
    return f"\n## {title}\n\n{table}"


def plot(recs: list[dict], path: pathlib.Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    by_task = defaultdict(list)
    for r in recs:
        if r["impl"] == "mjx":
            by_task[r["task"]].append((r["K"], r["steps_per_s"]))
    for i, (task, pts) in enumerate(sorted(by_task.items())):
        pts.sort()
        line, = ax.loglog(*zip(*pts), "o-", label=f"{task} MJX")
        cpu = [r for r in recs if r["task"] == task and r["impl"].startswith("mujoco.rollout")]
        if cpu:
            ax.axhline(cpu[0]["steps_per_s"], color=line.get_color(), ls="--", lw=1,
                       label=f"{task} {cpu[0]['impl']}")
    ax.set_xlabel("K (parallel rollouts)")
    ax.set_ylabel("physics steps / s")
    ax.grid(which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    from mjx_mips.experiment.store import atomic_savefig

    try:
        atomic_savefig(fig, path, dpi=110)  # a kill leaves the old picture or the new one
    finally:
        plt.close(fig)


def report(recs: list[dict], extra: str = "") -> str:
    devices = sorted({r["device"] for r in recs})
    dates = sorted({r["date"] for r in recs})
    commands = sorted({r.get("command", "") for r in recs})
    stacks = sorted({", ".join(f"{k} {v}" for k, v in r["versions"].items() if k in ("jax", "jaxlib", "mujoco", "mujoco_mjx", "warp_lang") and v)
                     for r in recs if r.get("versions")})
    head = (
        "# Benchmarks\n\n"
        f"Device: {', '.join(devices)}. Date: {', '.join(dates)}. Software: {'; '.join(stacks) or 'not recorded'}. Made by: "
        + "; ".join(f"`{c}`" for c in commands)
        + " (records in `benchmarks.json`; this page by `python sweeps/bench_report.py`).\n\n"
        "Steps are physics steps (K x (T - 1) x substeps per rollout batch). Times are medians of "
        "repeated calls after a warm-up; compile_s is the ahead-of-time compile.\n\n"
    )
    return (
        head
        + "## Targets\n\n" + targets_table(recs)
        + "\n## Batched MJX rollouts against mujoco.rollout\n\n![steps/s](benchmarks.png)\n\n"
        + rollout_table(recs)
        + _section("One policy-search iteration, by phase", iteration_table(recs))
        + _section("EM update against the printed equations in float64 NumPy", em_table(recs))
        + _section("The main job, start to exit (`sweeps/bench_default_run.py`)", default_run_table(recs))
        + extra
    )


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", default="results/benchmarks.json")
    p.add_argument("--out", default="results")
    p.add_argument("--extra", default=None, help="a Markdown file appended to the report")
    a = p.parse_args(argv)
    path = pathlib.Path(a.json)
    if not path.exists():
        print(f"error: --json {path} does not exist", file=sys.stderr)
        return 2
    try:
        recs = read_records(path)
        extra = read_extra(a.extra)
    except Refused as e:
        return fail(e)
    text = report(recs, extra)
    out = pathlib.Path(a.out)
    interrupts.check()  # a signal recorded during a lazy import: stop before writing anything
    try:
        out.mkdir(parents=True, exist_ok=True)
        plot(recs, out / "benchmarks.png")
        from mjx_mips.experiment.store import atomic_write

        atomic_write(out / "benchmarks.md", text.encode())
    except OSError as e:
        return fail(Refused(f"cannot write into --out={out}: {e.strerror or e}", CANNOT_WRITE))
    print(text)
    return 0


def read_extra(extra: str | None) -> str:
    """--extra's Markdown ("" without one). Raises Refused (status 2)."""
    if not extra:
        return ""
    try:
        return pathlib.Path(extra).read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise Refused(f"--extra {extra}: {getattr(e, 'strerror', None) or e}", BAD_INPUT) from None

