"""Does the batch size change who wins? Two results roots side by side, e.g. the CPU sweep at
K = 256 and the GPU sweep at K = 4096.

    python sweeps/compare_k.py --roots results/cpu_runs results/gpu_runs --at 40 --out results/k_ranking.md

Per task and method: the mean trajectory's reward (mean ± 95% CI over seeds) and its rank among
the methods, at each root's iterations in --at (and each root's last), and which methods tie with
the best (95% CIs overlapping). Then the noise of the MI profile at iteration 0, where every seed samples
the same prior, so that the spread over seeds of the profile's summaries is the estimator's and
the sampling's alone.

Prints the Markdown and, with --out, writes it there too (renamed into place whole). Exit status:
0 done, 2 bad input (an option, a root without runs), 6 --out cannot be written, 130 interrupted
(Ctrl-C or SIGTERM, at any instant: one line).
"""
from __future__ import annotations


from mjx_mips.analysis.k_comparison import batch_of, mi_noise_table, ranking_tables
from mjx_mips.commands.common import Parser, Refused, check_file_out, in_path, one_line_refusals, out_path, write_report
from mjx_mips.commands.tabulate import known_metric, parse_at
from mjx_mips.experiment.results import load_runs


@one_line_refusals
def main(argv=None) -> int:
    p = Parser(description=__doc__.splitlines()[0])
    p.add_argument("--roots", type=in_path, nargs="+", required=True, help="results roots that sweeps/run.py wrote (out=)")
    p.add_argument("--names", nargs="*", help="a short name per root (default: K=<batch>)")
    p.add_argument("--metric", default="mean_traj_reward")
    p.add_argument("--at", default="40", help="iteration counts to compare, comma-separated (each root's last is added)")
    p.add_argument("--out", type=out_path, help="write the Markdown here as well")
    p.add_argument("--header", default="", help="text put above the tables (commands, cards, dates)")
    a = p.parse_args(argv)
    if a.out:
        check_file_out(a.out)
    frames = [load_runs(r) for r in a.roots]
    for root, df in zip(a.roots, frames):
        if df.empty:
            raise Refused(f"--roots {root}: no */*/seed*/metrics.jsonl under it")
    if a.names and len(a.names) != len(a.roots):
        raise Refused(f"--names has {len(a.names)} names for {len(a.roots)} roots")
    at = parse_at(a.at)
    for df in frames:
        known_metric(df, a.metric)
    names = a.names or [f"K={batch_of(df)}" for df in frames]
    text = (f"# Does K change the ranking?\n\n{a.header}\n\n" + ranking_tables(frames, names, a.metric, at)
            + "\n## Noise of the MI profile at iteration 0 (mi_em; every seed samples the same prior)\n\n"
            + "n_bins is the automatic choice for K, so the MI values of different K are on different scales "
              "(at most log n_bins); the relative spread is comparable.\n\n" + mi_noise_table(frames, names))
    return write_report(text, a.out)

