"""mjx-mips: MI-weighted EM for ProMPs, with batched MuJoCo MJX rollouts.

Modules: promp (the ProMP pytree), mi (equal-frequency MI), reps (episodic REPS), em (weighted
EM, paper and reference variants), strategies (ask/tell policy search), rollout (MJX engine),
search (one policy-search iteration), backend (compiler options, quiet MJX import, versions).

Importing the package has no side effects: no environment variable or XLA flag is set.
"""
