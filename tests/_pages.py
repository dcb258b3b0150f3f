"""The committed study pages a command reproduces from the runs, each with its command as the page
says it was made (results/*.md: "Made by ..."), for tests/test_pages.py: every page's command run
on packed copies of the roots it reads gives the page, byte for byte.

A page's header (the paragraph under its title, which the command takes as --header, or --title
and --header) is read from the page itself: `header_of`. `{out}` in a command line is the folder
the test writes into; the page is compared with <out>/<written>. Pages one command line makes
(every task's table of one root) run it once: `made`.
"""
import pathlib

ROOT = pathlib.Path(__file__).resolve().parent.parent
RESULTS = ROOT / "results"


class Page:
    """results/<page> made by `python sweeps/<command>.py <argv>` (its header added), written as <out>/<written>."""

    def __init__(self, page: str, command: str, argv: list[str], written: str, roots: list[str], title: bool = False,
                 also: tuple[str, ...] = (), stale: str = ""):
        self.page, self.command, self.argv, self.written, self.roots, self.title = page, command, argv, written, roots, title
        self.also = also  # further outputs compared: (committed path, written name), e.g. the PNG beside
        # Why the committed page is older than its command's output now (a later commit changed
        # what the command writes from the same runs): the packed roots are then held to what the
        # command writes from the same roots as folders, not to the page. "" for a current page.
        self.stale = stale

    def __repr__(self) -> str:
        return self.page


def header_of(text: str) -> tuple[str, str]:
    """(title, header) of a page: its first line without '# ', and the paragraph after it."""
    title, _, rest = text.partition("\n\n")
    return title.removeprefix("# "), rest.partition("\n\n")[0]


def command_line(page: Page) -> tuple[str, ...]:
    """The page's command line, its header (and title) read from the committed page; {out} left
    for `resolved` to fill in."""
    title, header = header_of((RESULTS / page.page).read_text())
    return (*page.argv, *(["--title", title] if page.title else []), "--header", header)


def resolved(argv: tuple[str, ...], out: pathlib.Path) -> list[str]:
    """A command line with {out} replaced by the folder it writes into."""
    return [a.replace("{out}", str(out)) for a in argv]


class Made:
    """One command line and the pages it makes (tabulate writes every task's table at once: the
    pages of one root with one header are one command)."""

    def __init__(self, command: str, argv: tuple[str, ...], pages: list[Page]):
        self.command, self.argv, self.pages = command, argv, pages
        self.roots = sorted({r for p in pages for r in p.roots})
        self.stale = [p for p in pages if p.stale]

    def __repr__(self) -> str:
        return self.pages[0].page + (f"+{len(self.pages) - 1}" if len(self.pages) > 1 else "")


def made(pages: list[Page]) -> list[Made]:
    """The pages grouped by the command line that makes them, in the order of their first page."""
    groups: dict[tuple, list[Page]] = {}
    for page in pages:
        groups.setdefault((page.command, command_line(page)), []).append(page)
    return [Made(command, argv, group) for (command, argv), group in groups.items()]


CPU_TASKS = ("hole", "hole_insert", "multi_viapoint", "reach7", "synthetic", "viapoint", "viapoint_goal", "viapoint_switch")
GPU_TASKS = ("hole", "hole_insert", "multi_viapoint", "reach7", "synthetic", "viapoint", "viapoint_goal")

PAGES = (
    [Page(f"tables/{t}.md", "tabulate", ["--root", "results/cpu_runs", "--out", "{out}", "--at", "5,10,20"], f"{t}.md",
          ["cpu_runs"], also=((f"tables/{t}.png", f"{t}.png"),)) for t in CPU_TASKS]
    + [Page(f"tables/tuning-{t}.md", "tabulate", ["--root", "results/cpu_tuning_runs", "--out", "{out}", "--at", "10,20"],
            f"{t}.md", ["cpu_tuning_runs"]) for t in ("viapoint", "reach7")]
    + [Page(f"tables_gpu/{t}.md", "tabulate", ["--root", "results/gpu_runs", "--out", "{out}", "--at", "10,25,50"], f"{t}.md",
            ["gpu_runs"], also=((f"tables_gpu/{t}.png", f"{t}.png"),)) for t in GPU_TASKS]
    + [
        Page("k_ranking.md", "compare_k", ["--roots", "results/cpu_runs", "results/gpu_runs", "--names", "CPU K=256", "GPU K=4096",
                                           "--at", "10,40", "--out", "{out}/k_ranking.md"], "k_ranking.md", ["cpu_runs", "gpu_runs"]),
        Page("tuning.md", "choose_knob", ["--root", "results/cpu_tuning_runs", "--knobs", "pi2-h=10,cmaes-std_init=1.0",
                                          "--out", "{out}/tuning.md"], "tuning.md", ["cpu_tuning_runs"], title=True),
        Page("tuning_k4096.md", "choose_knob", ["--root", "results/gpu_tuning_runs", "--knobs", "pi2-h=10,cmaes-std_init=1.0",
                                                "--out", "{out}/tuning_k4096.md"], "tuning_k4096.md", ["gpu_tuning_runs"], title=True),
        Page("switch_timing.md", "switch_timing", ["--root", "results/cpu_switch_runs", "--checkpoints", "results/switch_checkpoints",
                                                   "--out", "{out}/switch_timing"], "switch_timing.md", ["cpu_switch_runs"],
             also=(("switch_timing.png", "switch_timing.png"),)),
        Page("switch_timing_long.md", "switch_timing", ["--root", "results/cpu_switch_runs_long", "--out", "{out}/switch_timing_long"],
             "switch_timing_long.md", ["cpu_switch_runs_long"], also=(("switch_timing_long.png", "switch_timing_long.png"),)),
        Page("switch_timing_mi.md", "switch_timing", ["--root", "results/cpu_mi_switch_runs", "--also", "results/cpu_switch_runs_long",
                                                      "--tasks", "viapoint_switch100,viapoint_switch200", "--out", "{out}/switch_timing_mi"],
             "switch_timing_mi.md", ["cpu_mi_switch_runs", "cpu_switch_runs_long"],
             also=(("switch_timing_mi.png", "switch_timing_mi.png"),)),
        Page("switch_timing_mi_early.md", "switch_timing", ["--root", "results/cpu_mi_switch_runs", "--also", "results/cpu_switch_runs",
                                                            "--tasks", "viapoint_switch,viapoint_switch50",
                                                            "--out", "{out}/switch_timing_mi_early"],
             "switch_timing_mi_early.md", ["cpu_mi_switch_runs", "cpu_switch_runs"],
             also=(("switch_timing_mi_early.png", "switch_timing_mi_early.png"),)),
        Page("mi_answer.md", "mi_answer", ["--switch-root", "results/cpu_mi_switch_runs", "results/cpu_switch_runs_long",
                                           "--fixed-root", "results/cpu_mi_fixed_runs", "results/cpu_runs", "--out", "{out}/mi_answer"],
             "mi_answer.md", ["cpu_mi_switch_runs", "cpu_switch_runs_long", "cpu_mi_fixed_runs", "cpu_runs"],
             also=(("mi_answer.png", "mi_answer.png"),)),
        Page("mi_answer_k.md", "mi_answer", ["--switch-root", "results/cpu_mi_k256_runs", "results/cpu_mi_switch_runs",
                                             "results/cpu_switch_runs_long", "results/gpu_mi_k4096_policy_h200_runs",
                                             "--fixed-root", "results/cpu_mi_k256_runs", "results/cpu_mi_fixed_runs", "results/cpu_runs",
                                             "results/gpu_mi_k4096_policy_h200_runs", "--rules", "results/mi_weighting_k.md",
                                             "--out", "{out}/mi_answer_k"],
             "mi_answer_k.md", ["cpu_mi_k256_runs", "cpu_mi_switch_runs", "cpu_switch_runs_long", "gpu_mi_k4096_policy_h200_runs",
                                "cpu_mi_fixed_runs", "cpu_runs"],
             also=(("mi_answer_k.png", "mi_answer_k.png"),)),
        Page("mi_answer_panda.md", "mi_answer", ["--switch-root", "results/cpu_panda_switch_k256_runs", "results/gpu_panda_k4096_h200_runs",
                                                 "--fixed-root", "results/cpu_panda_k256_runs", "results/gpu_panda_k4096_h200_runs",
                                                 "--fixed-tasks", "panda_reach,panda_push", "--switches", "100", "--separation",
                                                 "--rules", "results/mi_weighting_panda.md", "--out", "{out}/mi_answer_panda"],
             "mi_answer_panda.md", ["cpu_panda_switch_k256_runs", "gpu_panda_k4096_h200_runs", "cpu_panda_k256_runs"],
             also=(("mi_answer_panda.png", "mi_answer_panda.png"),)),
        Page("blend_step.md", "blend_step", ["--root", "results/cpu_switch_runs", "--checkpoints", "results/switch_checkpoints",
                                             "--out", "{out}/blend_step.md"], "blend_step.md", ["cpu_switch_runs"],
             stale="made at 4b8986d (2026-12-17); it re-simulates the batch at the switch, whose numbers moved in the "
                   "third digit since (de80f96's full-float32 products, the likely cause)"),
    ]
)
LOOSE = ("switch_checkpoints",)  # read by the pages' commands, not a root of runs: it stays a folder
