"""Choose a baseline's main knob by the rule written before the tuning runs (results/gpu_sweep.md,
"Tuned where compared").

The command: mjx_mips/commands/choose_knob.py (its docstring, or `python sweeps/choose_knob.py --help`).
"""
if __name__ == "__main__":
    from mjx_mips.experiment import interrupts  # the standard library only

    interrupts.install()  # from here on Ctrl-C and SIGTERM are one line and status 130 (imports included)
    from mjx_mips.commands import choose_knob

    interrupts.run_main(choose_knob.main)  # --out is renamed into place whole
