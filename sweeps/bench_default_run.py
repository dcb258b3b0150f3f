"""The main job's wall time, start-up included: `python sweeps/run.py task=viapoint batch=4096
iterations=100` from a cold compilation cache (an empty folder), then again warm.

The command: mjx_mips/commands/bench_default_run.py (its docstring, or `python sweeps/bench_default_run.py --help`).
"""
if __name__ == "__main__":
    from mjx_mips.experiment import interrupts  # the standard library only

    interrupts.install()  # from here on Ctrl-C and SIGTERM are one line and status 130 (imports included)
    from mjx_mips.commands import bench_default_run

    interrupts.run_main(bench_default_run.main)  # benchmarks.json is renamed into place whole
