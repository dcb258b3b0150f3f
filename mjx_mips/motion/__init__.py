"""The learned motion of a run: exported (export.py), replayed in MuJoCo C (replay.py), rendered (render.py)."""
