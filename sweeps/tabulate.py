"""Learning-curve tables and plots over seeds, from the run folders that sweeps/run.py writes.

The command: mjx_mips/commands/tabulate.py (its docstring, or `python sweeps/tabulate.py --help`).
"""
if __name__ == "__main__":
    from mjx_mips.experiment import interrupts  # the standard library only

    interrupts.install()  # from here on Ctrl-C and SIGTERM are one line and status 130 (imports included)
    from mjx_mips.commands import tabulate

    interrupts.run_main(tabulate.main)  # every file is renamed into place whole
