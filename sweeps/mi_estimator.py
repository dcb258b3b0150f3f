"""The equal-frequency MI estimator measured against known answers: bias and spread over K and B.

The command: mjx_mips/commands/mi_estimator.py (its docstring, or `python sweeps/mi_estimator.py --help`).
"""
if __name__ == "__main__":
    from mjx_mips.experiment import interrupts  # the standard library only

    interrupts.install()  # from here on Ctrl-C and SIGTERM are one line and status 130 (imports included)
    from mjx_mips.commands import mi_estimator

    interrupts.run_main(mi_estimator.main)  # the table is renamed into place whole
