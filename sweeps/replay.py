"""Replay a run's learned motion in plain MuJoCo (C, float64) and compare it with MJX (sim-to-sim).

The command: mjx_mips/commands/replay.py (its docstring, or `python sweeps/replay.py --help`).
"""
if __name__ == "__main__":
    from mjx_mips.experiment import interrupts  # the standard library only

    interrupts.install()  # from here on Ctrl-C and SIGTERM are one line and status 130 (imports included)
    from mjx_mips.commands import replay

    interrupts.run_main(replay.main)  # the report is renamed into place whole
