"""What the numerical policy buys and costs: each part at TF32 against full float32, on a GPU.

The command: mjx_mips/commands/precision.py (its docstring, or `python sweeps/precision.py --help`).
"""
if __name__ == "__main__":
    from mjx_mips.experiment import interrupts  # the standard library only

    interrupts.install()  # from here on Ctrl-C and SIGTERM are one line and status 130 (imports included)
    from mjx_mips.commands import precision

    interrupts.run_main(precision.main)  # the table is renamed into place whole
