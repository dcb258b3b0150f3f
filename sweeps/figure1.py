"""The paper's Fig. 1 on the `synthetic` task: the printed method, the two per-timestep variants and
both references.

The command: mjx_mips/commands/figure1.py (its docstring, or `python sweeps/figure1.py --help`).
"""
if __name__ == "__main__":
    from mjx_mips.experiment import interrupts  # the standard library only

    interrupts.install()  # from here on Ctrl-C and SIGTERM are one line and status 130 (imports included)
    from mjx_mips.commands import figure1

    interrupts.run_main(figure1.main)  # each file is renamed into place whole
