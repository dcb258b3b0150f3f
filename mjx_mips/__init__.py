"""mjx-mips: MI-weighted EM for ProMPs, with batched MuJoCo MJX rollouts.

Numerics: promp (the ProMP pytree), mi (equal-frequency MI), reps (episodic REPS), em (weighted
EM, paper and reference variants), oracles (the printed equations in float64). Search: task (what
the core needs of a task), rollout (MJX engine), methods (one module per policy-search method),
search (one iteration). Experiments: experiment (settings, run folders, the command line).
Plumbing: backend (compiler options, quiet MJX import, versions), validation (settings), masking,
gl (the OpenGL backend MuJoCo's renderer gets).
docs/architecture.md draws the layers.

Importing the package has no side effects: no environment variable or XLA flag is set.
"""


def __getattr__(name: str):
    """`mjx_mips.train`: a whole search from Python (experiment/train.py), imported on first use."""
    if name == "train":
        from mjx_mips.experiment.train import train

        return train
    raise AttributeError(f"module 'mjx_mips' has no attribute {name!r}")
