"""The remembered relevance e_t(t) of an MI method over the iterations, as a heat map.

The command: mjx_mips/commands/relevance_map.py (its docstring, or `python sweeps/relevance_map.py --help`).
"""
if __name__ == "__main__":
    from mjx_mips.experiment import interrupts  # the standard library only

    interrupts.install()  # from here on Ctrl-C and SIGTERM are one line and status 130 (imports included)
    from mjx_mips.commands import relevance_map

    interrupts.run_main(relevance_map.main)  # the PNG is renamed into place whole
