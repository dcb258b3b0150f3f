"""Pack a results root: its runs as one table (Parquet and CSV.gz), its folders as one archive.

The command: mjx_mips/commands/pack.py (its docstring, or `python sweeps/pack.py --help`).
"""
if __name__ == "__main__":
    from mjx_mips.experiment import interrupts  # the standard library only

    interrupts.install()  # from here on Ctrl-C and SIGTERM are one line and status 130 (imports included)
    from mjx_mips.commands import pack

    interrupts.run_main(pack.main)  # every file is renamed into place whole
