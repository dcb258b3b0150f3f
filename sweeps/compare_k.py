"""Does the batch size change who wins? Two results roots side by side.

The command: mjx_mips/commands/compare_k.py (its docstring, or `python sweeps/compare_k.py --help`).
"""
if __name__ == "__main__":
    from mjx_mips.experiment import interrupts  # the standard library only

    interrupts.install()  # from here on Ctrl-C and SIGTERM are one line and status 130 (imports included)
    from mjx_mips.commands import compare_k

    interrupts.run_main(compare_k.main)  # --out is renamed into place whole
