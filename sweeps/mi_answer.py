"""Does MI weighting pay? The answer table of results/mi_weighting.md's study, from its runs.

The command: mjx_mips/commands/mi_answer.py (its docstring, or `python sweeps/mi_answer.py --help`).
"""
if __name__ == "__main__":
    from mjx_mips.experiment import interrupts  # the standard library only

    interrupts.install()  # from here on Ctrl-C and SIGTERM are one line and status 130 (imports included)
    from mjx_mips.commands import mi_answer

    interrupts.run_main(mi_answer.main)
