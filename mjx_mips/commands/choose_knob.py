"""Choose a baseline's main knob by the rule written before the tuning runs (results/gpu_sweep.md, "Tuned where compared").

    python sweeps/choose_knob.py --root results/cpu_tuning_runs --knobs pi2-h=10,cmaes-std_init=1.0 --out <md>

Each knob is given as <label prefix>=<incumbent value>. The runs are labelled <prefix><value>
(`label=pi2-h${method.h}`), one label per value. Per knob and task: the
value with the best mean-trajectory reward after --at iterations (the mean over seeds) is the
best; a value whose 95% Student-t CI overlaps the best's is tied with it; if the incumbent is the
best or tied with it, the incumbent is chosen, else the best. Across tasks: if one value is the
best or tied on every task, the suite takes it (the incumbent first, then the best mean rank),
else each task keeps its own choice. Success and iterations to 50% are shown, and do not decide.

Prints the Markdown and, with --out, writes it there too (renamed into place whole). Exit status:
0 done, 2 bad input (an option, no such runs, a diverged seed), 6 --out cannot be written, 130
interrupted (Ctrl-C or SIGTERM, at any instant: one line).
"""
from __future__ import annotations


from mjx_mips.analysis.knob_choice import report
from mjx_mips.commands.common import Parser, Refused, check_file_out, in_path, one_line_refusals, out_path, positive, write_report
from mjx_mips.experiment.results import load_runs


def parse_knobs(text: str) -> list[tuple[str, str]]:
    """'pi2-h=10,cmaes-std_init=1.0' -> [('pi2-h', '10'), ('cmaes-std_init', '1.0')]."""
    pairs = [item.partition("=") for item in text.split(",")]
    if not text or any(not k or not sep or not v for k, sep, v in pairs):
        raise ValueError(f"--knobs {text!r}: expected <label prefix>=<incumbent value>[,...], e.g. pi2-h=10")
    return [(k, v) for k, _, v in pairs]


@one_line_refusals
def main(argv=None) -> int:
    p = Parser(description=__doc__.splitlines()[0])
    p.add_argument("--root", type=in_path, required=True, help="results root that sweeps/run.py wrote (out=)")
    p.add_argument("--knobs", required=True, help="<label prefix>=<incumbent value>[,...], e.g. pi2-h=10,cmaes-std_init=1.0")
    p.add_argument("--at", type=positive, default=40, help="iterations after which the reward decides")
    p.add_argument("--title", default="Choosing the baselines' knobs (the rule of results/gpu_sweep.md)")
    p.add_argument("--header", default="", help="text put under the title (commands, card, date)")
    p.add_argument("--out", type=out_path, help="write the Markdown here as well")
    a = p.parse_args(argv)
    if a.out:
        check_file_out(a.out)
    try:
        knobs = parse_knobs(a.knobs)
    except ValueError as e:
        raise Refused(str(e)) from None
    df = load_runs(a.root)
    if df.empty:
        raise Refused(f"--root {a.root}: no */*/seed*/metrics.jsonl under it")
    try:
        parts = [f"## {knob}<value> (incumbent {incumbent})\n\n" + report(df, knob, incumbent, a.at) for knob, incumbent in knobs]
    except ValueError as e:
        raise Refused(str(e)) from None
    text = f"# {a.title}\n\n{a.header}\n\n" + "\n".join(parts)
    return write_report(text, a.out)

