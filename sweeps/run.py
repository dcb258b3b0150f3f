"""The main job: policy search with a ProMP on one task, from the command line (Hydra).

    python sweeps/run.py task=viapoint                               # defaults: method=mi_em, seed=0
    python sweeps/run.py task=reach7 method=reward_em batch=4096 iterations=200 seed=3
    python sweeps/run.py -m task=viapoint,reach7 method=mi_em,reward_em,pi2 n_seeds=5

Writes <out>/<task>/<label>/seed<k>/{config.yaml, metrics.jsonl, checkpoint.npz, summary.json}.
`python sweeps/run.py --cfg job` prints every setting; mjx_mips/experiment/cli.py says the rest.
"""
import os
import sys

# jaxlib's CPU LAPACK calls OpenBLAS, whose own threads fight XLA's (batched QR in the weighted
# E-step ran ~30x slower on 2 cores); XLA already parallelises across the batch. Read when
# OpenBLAS loads, so it is set before anything imports it.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")



def main() -> int:
    from mjx_mips import backend
    from mjx_mips.experiment import cli

    backend.enable_compilation_cache()
    return cli.main(sys.argv[1:])


if __name__ == "__main__":
    sys.exit(main())
