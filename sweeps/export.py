"""Export a run's learned motion: desired joint trajectories at the control rate, and their MJX
paths.

The command: mjx_mips/commands/export.py (its docstring, or `python sweeps/export.py --help`).
"""
if __name__ == "__main__":
    from mjx_mips.experiment import interrupts  # the standard library only

    interrupts.install()  # from here on Ctrl-C and SIGTERM are one line and status 130 (imports included)
    from mjx_mips.commands import export

    interrupts.run_main(export.main)  # each file is renamed into place whole
