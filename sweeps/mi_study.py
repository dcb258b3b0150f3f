"""Does MI weighting pay? The runs of the study (results/mi_weighting.md), as command lines of
sweeps/run.py, run in one process.

The command: mjx_mips/commands/mi_study.py (its docstring, or `python sweeps/mi_study.py --help`).
"""
if __name__ == "__main__":
    from mjx_mips.experiment import interrupts  # the standard library only

    interrupts.install()  # from here on Ctrl-C and SIGTERM are one line and status 130 (imports included)
    from mjx_mips.commands import mi_study

    interrupts.run_main(mi_study.main, mi_study.INTERRUPTED)
