"""See the motion: a GIF (and an mp4) and a filmstrip PNG of a run's search distribution, at the
start of the search and at its end (the run's checkpoint), or every N iterations, with the targets
drawn.

The command: mjx_mips/commands/render.py (its docstring, or `python sweeps/render.py --help`).
"""
if __name__ == "__main__":
    from mjx_mips.experiment import interrupts  # the standard library only

    interrupts.install()  # from here on Ctrl-C and SIGTERM are one line and status 130 (imports included)
    from mjx_mips.commands import render

    interrupts.run_main(render.main)  # the outputs are renamed into place whole, so none is half-written
