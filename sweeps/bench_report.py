"""Turn benchmark records (sweeps/bench.py's benchmarks.json) into results/benchmarks.md and a log-
log plot of MJX steps/s against K with the mujoco.rollout line.

The command: mjx_mips/commands/bench_report.py (its docstring, or `python sweeps/bench_report.py --help`).
"""
if __name__ == "__main__":
    from mjx_mips.experiment import interrupts  # the standard library only

    interrupts.install()  # from here on Ctrl-C and SIGTERM are one line and status 130 (imports included)
    from mjx_mips.commands import bench_report

    interrupts.run_main(bench_report.main)  # each file is renamed into place whole
