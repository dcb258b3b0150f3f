"""The main job: policy search with a ProMP on one task, from the command line (Hydra).

    python sweeps/run.py task=viapoint                               # defaults: method=mi_em, seed=0
    python sweeps/run.py task=reach7 method=reward_em batch=4096 iterations=200 seed=3
    python sweeps/run.py -m task=viapoint,reach7 method=mi_em,reward_em,pi2 n_seeds=5

Writes <out>/<task>/<label>/seed<k>/{config.yaml, metrics.jsonl, checkpoint.npz, summary.json}.
`python sweeps/run.py --cfg job` prints every setting; mjx_mips/experiment/cli.py says the rest.
"""
try:  # from the first statement on, Ctrl-C (or SIGTERM) is one line and exit status 130, imports included
    import os
    import sys

    if __name__ == "__main__":
        from mjx_mips.experiment import interrupts  # the standard library only: imported in milliseconds

        interrupts.install()

    # jaxlib's CPU LAPACK calls OpenBLAS, whose own threads fight XLA's (batched QR in the weighted
    # E-step ran ~30x slower on 2 cores); XLA already parallelises across the batch. Read when
    # OpenBLAS loads, so it is set before anything imports it.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

    def main() -> int:
        from mjx_mips import backend
        from mjx_mips.experiment import cli, interrupts

        interrupts.check()  # a Ctrl-C during the imports (recorded, not raised, there)
        backend.enable_compilation_cache()
        return cli.main(sys.argv[1:])

    if __name__ == "__main__":
        status = main()
        if status == 130:  # interrupted: leave without finalisation (interrupts.leave says why)
            interrupts.leave(status)
        # a signal during Python's exit no longer kills the finished run; after a success, every
        # file is written and closed, so Python's and JAX's teardown is skipped
        interrupts.finish(status, finalise=status != 0)
except SystemExit:
    raise
except BaseException as e:
    import sys

    interrupts = sys.modules.get("mjx_mips.experiment.interrupts")
    if __name__ != "__main__" or not (isinstance(e, KeyboardInterrupt) or (interrupts and interrupts.interrupted())):
        raise
    print("interrupted; rerun the same command to resume", file=sys.stderr)  # any error after a Ctrl-C is the Ctrl-C
    if interrupts:
        interrupts.leave(130)
    sys.exit(130)  # interrupted before the handler was in place: nothing of JAX's to finalise yet
