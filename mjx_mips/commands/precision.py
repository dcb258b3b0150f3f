"""What the numerical policy buys and costs: each part at the default matrix-product precision
(TF32 on recent NVIDIA GPUs) against full float32, and the search that exploded at both.

    python sweeps/precision.py --out results/precision.md          # on a GPU
    python sweeps/precision.py --precisions highest,tf32-emulated  # anywhere: TF32 emulated (mjx_mips.numerics)

Per task of --tasks: one mi_em_cond iteration (memory=test) at --K, each part (the rollout with its
physics and trajectory maps, the MI profile and its null, REPS, the EM, the conditional, the whole
update) traced at each precision alone: its median time over --repeats calls, how far its outputs
move from full float32's (relative to the largest), and the EM's from the float64 equations
(mjx_mips.oracles, on 128 trajectories). Then the search of --search-method on --search-task at
--K for --search-iterations, entirely at each precision: when (if ever) it turned non-finite, and
its sigma_trace (mjx_mips.analysis.precision).

Prints the Markdown and, with --out, writes it there too (renamed into place whole). Exit status: 0
done, 2 bad input (an option), 6 --out cannot be written, 130 interrupted (Ctrl-C or SIGTERM, at
any instant: one line).
"""
from __future__ import annotations

import shlex
import sys
import time

from mjx_mips.commands.common import (Parser, Refused, batch_size, check_file_out, one_line_refusals, out_path, positive,
                                      write_report)


@one_line_refusals
def main(argv=None) -> int:
    p = Parser(description=__doc__.splitlines()[0])
    p.add_argument("--tasks", default="viapoint,reach7,hole_insert", help="tasks of the parts' table, comma-separated")
    p.add_argument("--K", type=batch_size, default=4096, help="the batch of rollouts, as run.py's batch=")
    p.add_argument("--repeats", type=positive, default=5)
    p.add_argument("--search-task", default="viapoint_switch100")
    p.add_argument("--search-method", default="mi_em_cond")
    p.add_argument("--search-memory", default="max", help="the remembering methods' method.memory (max: the configuration "
                   "that exploded on the H200, 2026-12-21)")
    p.add_argument("--search-iterations", type=positive, default=70)
    p.add_argument("--precisions", default="default,highest", help="comma-separated, of default (the backend's own: "
                   "TF32 on recent NVIDIA GPUs, float32 on a CPU), highest (full float32), tf32-emulated (every product's "
                   "operands rounded to TF32's mantissa, on any machine; in the search, the update phase's)")
    p.add_argument("--out", type=out_path, help="write the Markdown here as well")
    a = p.parse_args(argv)
    from mjx_mips.analysis.precision import CHOICES

    precisions = tuple(x for x in a.precisions.split(",") if x)
    if not precisions or any(x not in CHOICES for x in precisions) or len(set(precisions)) < len(precisions):
        raise Refused(f"--precisions={a.precisions!r}: name one or more of {', '.join(CHOICES)}, comma-separated, each once")
    if a.out:
        check_file_out(a.out)
    from mjx_mips.analysis.precision import device_line, markdown, part_rows, search_rows
    from mjx_mips.methods import MEMORIES, method_names
    from mjx_mips.tasks import get_task, task_names

    if a.search_method not in method_names():
        raise Refused(f"--search-method={a.search_method!r}: choose among {', '.join(method_names())}")
    if a.search_memory not in MEMORIES:
        raise Refused(f"--search-memory={a.search_memory!r}: choose among {', '.join(MEMORIES)}")
    names = [t for t in a.tasks.split(",") if t]
    for t in names + [a.search_task]:
        if t not in task_names():
            raise Refused(f"task {t!r}: choose among {', '.join(task_names())}")
    t0 = time.time()
    parts = []
    for name in names:
        parts += [r | {"task": name} for r in part_rows(get_task(name), a.K, a.repeats, precisions)]
        print(f"[{name}] parts measured ({time.time() - t0:.0f} s)", file=sys.stderr)
    params = {"memory": a.search_memory} if a.search_method in ("mi_em_cond", "mi_em_mix") else {}
    search = [r | {"task": a.search_task, "method": a.search_method + (f" (memory={a.search_memory})" if params else ""),
                   "K": a.K} for r in search_rows(get_task(a.search_task), a.search_method, a.K, a.search_iterations, params, precisions=precisions)]
    header = (f"# The numerical policy, measured\n\nMade by `python sweeps/precision.py {shlex.join(sys.argv[1:] if argv is None else argv)}` on "
              f"{device_line()}, {time.strftime('%Y-%m-%d')} ({time.time() - t0:.0f} s). \"default\" is the backend's own "
              "matrix-product precision (TF32 on recent NVIDIA GPUs; on a CPU float32), \"highest\" full float32, the policy's "
              "(mjx_mips/numerics.py, docs/method.md \"Numerical policy\").")
    return write_report(markdown(parts, search, header), a.out)
