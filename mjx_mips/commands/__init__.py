"""The commands of sweeps/, one module each with main(argv) -> exit status; sweeps/<name>.py runs it."""
