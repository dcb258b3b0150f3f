"""The logic of the studies under results/, with public names; sweeps/<name>.py are their commands.

    mi_weighting   does MI weighting pay? the late-switch re-success against the fixed-task cost
"""
