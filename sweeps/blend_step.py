"""How far mi_em_blend's first update after the goal switch moves its mean, against the fit it
blends towards.

The command: mjx_mips/commands/blend_step.py (its docstring, or `python sweeps/blend_step.py --help`).
"""
if __name__ == "__main__":
    from mjx_mips.experiment import interrupts  # the standard library only

    interrupts.install()  # from here on Ctrl-C and SIGTERM are one line and status 130 (imports included)
    from mjx_mips.commands import blend_step

    interrupts.run_main(blend_step.main)  # the table is renamed into place whole
