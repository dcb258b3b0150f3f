#!/usr/bin/env bash
# The CPU learning sweep behind results/tables: every task x the six methods (+ mi_em's weighted
# E-step) x 5 seeds (one program each) at K = 256, 40 iterations (viapoint_switch 60), the six
# evosax strategies on viapoint and reach7, then the baselines' knobs on viapoint and reach7. About 3 hours
# on 2 cores; rerunning resumes what is unfinished.
#   bash sweeps/cpu_sweep.sh [out] [tuning_out]
#   python sweeps/tabulate.py --root <out> --out results/tables --at 5,10,20
set -euo pipefail
R=${1:-results/cpu_runs}
T=${2:-results/cpu_tuning_runs}
M=mi_em,reward_em,pi2,cmaes,mi_em_blend,mi_em_tempered
export OPENBLAS_NUM_THREADS=1
run() { python3 sweeps/run.py -m "$@" n_seeds=5 batch=256 progress=false; }
run task=synthetic,viapoint,viapoint_goal,multi_viapoint,reach7 method=$M iterations=40 out=$R
run task=synthetic,viapoint,viapoint_goal,multi_viapoint,reach7 method=mi_em method.estep=weighted iterations=40 out=$R
run task=viapoint_switch method=$M iterations=60 out=$R
run task=viapoint,reach7 method=evosax method.strategy=sep_cma_es,open_es,pgpe,snes,xnes,simple_ga iterations=40 out=$R
run task=hole,hole_insert method=$M iterations=40 out=$R
run task=viapoint,reach7 method=cmaes method.std_init=0.3,1.0,2.0 'label=cmaes-std_init${method.std_init}' iterations=40 out=$T
run task=viapoint,reach7 method=pi2 method.h=3,10,30,100 'label=pi2-h${method.h}' iterations=40 out=$T
