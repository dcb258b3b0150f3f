"""Benchmarks: batched MJX rollouts against mujoco.rollout, one policy-search iteration by phase,
and the EM update against the printed equations in float64 NumPy.

The command: mjx_mips/commands/bench.py (its docstring, or `python sweeps/bench.py --help`).
"""
if __name__ == "__main__":
    from mjx_mips.experiment import interrupts  # the standard library only

    interrupts.install()  # from here on Ctrl-C and SIGTERM are one line and status 130 (imports included)
    from mjx_mips.commands import bench

    interrupts.run_main(bench.main)
