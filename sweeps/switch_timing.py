"""When does kept exploration pay? The gain in re-learning after a goal appears, against when it
appears.

The command: mjx_mips/commands/switch_timing.py (its docstring, or `python sweeps/switch_timing.py --help`).
"""
if __name__ == "__main__":
    from mjx_mips.experiment import interrupts  # the standard library only

    interrupts.install()  # from here on Ctrl-C and SIGTERM are one line and status 130 (imports included)
    from mjx_mips.commands import switch_timing

    interrupts.run_main(switch_timing.main)
