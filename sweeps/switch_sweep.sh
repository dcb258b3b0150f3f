#!/usr/bin/env bash
# When does kept exploration pay? The switch task with its goal appearing at search iteration
# 20, 50 and 100 (viapoint_switch, viapoint_switch50, viapoint_switch100), the reference
# (reward_em), mi_em_blend and PI2, 10 seeds as one program each, K = 256; 40 iterations after
# the switch at 20, 30 after those at 50 and 100 (at 20 the reference re-succeeded in about 10). Each
# run keeps its checkpoints (keep_checkpoints=true), so the distribution at the switch can be
# re-simulated. About 2 h 30 min on 2 cores; rerunning resumes what is unfinished.
#   bash sweeps/switch_sweep.sh [out] [long_out]
#   python sweeps/switch_timing.py --root <out> --out results/switch_timing
#   python sweeps/switch_timing.py --root <long_out> --out results/switch_timing_long
# The last line runs the switch at 100 again with 100 iterations after it (30 were too few to
# tell), into its own root; its first 130 iterations log the same numbers as the 130-iteration run.
set -euo pipefail
R=${1:-results/cpu_switch_runs}
L=${2:-results/cpu_switch_runs_long}
export OPENBLAS_NUM_THREADS=1
run() { python3 sweeps/run.py -m "$@" method=reward_em,mi_em_blend,pi2 n_seeds=10 batch=256 keep_checkpoints=true progress=false; }
run task=viapoint_switch iterations=60 out=$R
run task=viapoint_switch50 iterations=80 out=$R
run task=viapoint_switch100 iterations=130 out=$R
run task=viapoint_switch100 iterations=200 out=$L
