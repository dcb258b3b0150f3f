#!/usr/bin/env bash
# The project's GPU results, made on an offline GPU host in one call each (wheels from
# sweeps/fetch_wheels.sh in .whl/; everything lands under $OUT).
#   bash sweeps/gpu_session.sh bench               # GPU import check, the main job's wall time, sweeps/bench.py
#   bash sweeps/gpu_session.sh sweep "ARGS" ...    # one `python sweeps/run.py -m ARGS` per argument, out=$RUNS
#                                                  # (default /tmp/runs), packed into $OUT/runs.tgz (resuming
#                                                  # the runs in .gpu_runs/runs.tgz)
#   bash sweeps/gpu_session.sh all "ARGS" ...      # bench (BENCH_SECONDS), then the sweep in the time left
#   bash sweeps/gpu_session.sh speed               # sweeps/bench.py alone (BENCH_ARGS), into $OUT/bench
#   bash sweeps/gpu_session.sh tests               # the CPU test suite under this host's JAX
#   bash sweeps/gpu_session.sh suite               # the GPU-platform test, then the CPU suite (TIER=fast|full) with
#                                                  # its 15 slowest tests, into $OUT/tests_<tier>.log
#   bash sweeps/gpu_session.sh install             # the wheels alone (before a mode started in the background)
#   bash sweeps/gpu_session.sh precision           # sweeps/precision.py (PRECISION_ARGS): each part at TF32 against
#                                                  # float32, into $OUT/precision.md
#   bash sweeps/gpu_session.sh maps                # sweeps/relevance_map.py with memory=test at MAP_BATCH (4096) on
#                                                  # viapoint, multi_viapoint (40) and viapoint_switch100 (130 iterations)
#   bash sweeps/gpu_session.sh study NAME "ARGS" ...   # one `python sweeps/mi_study.py ARGS --out $RUNS/NAME` per
#                                                  # argument, packed into $OUT/NAME.tgz (resuming .gpu_runs/NAME.tgz)
#   bash sweeps/gpu_session.sh stage               # keep the carried .warp/part-* (sweeps/stage_warp.sh, one or more a
#                                                  # call, calls back to back); once all are here, unpack them into
#                                                  # /tmp/site (the project's wheels and MuJoCo Warp: no .whl needed);
#                                                  # exit 3 while parts are still to come
#   bash sweeps/gpu_session.sh warp                # physics=warp against physics=jax: sweeps/bench.py --physics jax,warp
#                                                  # --seeds 10 (WARP_BENCH_ARGS, e.g. "--tasks viapoint,reach7"), into $OUT/warp
#   bash sweeps/gpu_session.sh startup             # the main job's wall time, cold and warm, STARTUP_REPEATS (2) times, with
#                                                  # each physics installed, and where its time goes (sweeps/bench_default_run.py's
#                                                  # parts, imports, tracing, each program's compile), into $OUT/startup (~3 min;
#                                                  # MuJoCo Warp's rows only where the warp extra is staged)
#   bash sweeps/gpu_session.sh physics             # sweeps/bench.py on viapoint and reach7: rollouts at K = 4096 and 65536, the
#                                                  # iteration and the step's profile at 4096, with the tasks' own substeps, then
#                                                  # with --substeps 1 (PHYSICS_ARGS: more bench options), into $OUT/physics (~5 min)
#   bash sweeps/gpu_session.sh share               # one mi_study invocation (SHARE_ARGS, default the K = 4096 fixed10 part's
#                                                  # `compared` lines: 16), each line's compile seconds and the study's share at
#                                                  # the end, into $OUT/share.log; the runs in /tmp/share_runs, not packed (~5-6 min)
# Warp: the `warp` mode (and startup's and bench's warp rows) needs the warp extra staged
# (`bash sweeps/stage_warp.sh`, two or more calls); every other mode runs on the project's
# dependencies alone: `bash sweeps/stage_warp.sh --no-warp` (one part, ~7 MB, beside the ~50 MB
# tracked tree that every call carries; .whl from fetch_wheels.sh no longer fits beside it), then
# carry [".warp/part-00", ".warp/SHA256SUMS"]: bash sweeps/gpu_session.sh stage && bash sweeps/gpu_session.sh <mode>
# WITH_TESTS=1 also runs the CPU test suite in the background of a sweep (the host's spare cores).
# SECONDS_LEFT bounds the whole call (default 520 s) so that what finished is packed before a kill.
set -uo pipefail
# Installed once per machine, so that two modes can share one call (WHEELS: another wheel folder);
# `stage` installs from the staged parts instead.
if [ "${1:-bench}" != stage ]; then
  [ -f /tmp/site/.installed ] || { python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site "${WHEELS:-.whl}"/*.whl && touch /tmp/site/.installed; } || exit 1
fi
# The host runs the checkout uninstalled (PYTHONPATH): link tasks/ and sweeps/ in where an install
# puts them (pyproject's package-dir: mjx_mips.tasks, mjx_mips.sweeps).
for d in tasks sweeps; do [ -e "mjx_mips/$d" ] || ln -s "../$d" "mjx_mips/$d"; done
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1 MJX_MIPS_CACHE=/tmp/jax_cache OPENBLAS_NUM_THREADS=1
OUT=${OUT:-/tmp/out}
RUNS=${RUNS:-/tmp/runs}  # the sweep's out= (a .gpu_runs/runs.tgz to resume holds a folder of this name)
mkdir -p "$OUT"
end=$((SECONDS + ${SECONDS_LEFT:-520}))
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$OUT/gpu.txt"
python3 -c "import jax, jaxlib; print('jax', jax.__version__, 'jaxlib', jaxlib.__version__, jax.devices())" | tee -a "$OUT/gpu.txt"

bench() {
  # import mjx_mips + a jitted MJX rollout in a fresh process, on the GPU (conftest defaults to the CPU)
  JAX_PLATFORMS=cuda python3 -m pytest -q -p no:cacheprovider tests/test_backend.py 2>&1 | tee "$OUT/test_backend_gpu.log"
  python3 sweeps/bench_default_run.py --out "$OUT" ${DEFAULT_RUN_ARGS:-} 2>&1 | tee "$OUT/default_run.log"
  timeout "${BENCH_SECONDS:-400}" python3 sweeps/bench.py --out "$OUT" ${BENCH_ARGS:-} 2>&1 | tee "$OUT/bench.log"
}

speed() {
  mkdir -p "$OUT/bench"
  timeout "${BENCH_SECONDS:-400}" python3 sweeps/bench.py --out "$OUT/bench" ${BENCH_ARGS:-} 2>&1 | tee "$OUT/bench.log"
}

tests() {
  JAX_PLATFORMS=cpu timeout "${TEST_SECONDS:-540}" python3 -m pytest -q -p no:cacheprovider tests > "$OUT/tests_cpu.log" 2>&1
  echo "tests exit $?" >> "$OUT/tests_cpu.log"
}

suite() {
  JAX_PLATFORMS=cuda python3 -m pytest -q -p no:cacheprovider tests/test_backend.py > "$OUT/tests_gpu_platform.log" 2>&1
  echo "exit $?" >> "$OUT/tests_gpu_platform.log"
  local tier=${TIER:-fast} flags=""
  [ "$tier" = full ] && flags="--full"
  JAX_PLATFORMS=cpu timeout "${TEST_SECONDS:-540}" python3 -m pytest -q -p no:cacheprovider tests $flags \
    --durations=15 ${TEST_ARGS:-} > "$OUT/tests_$tier.log" 2>&1
  echo "exit $?" >> "$OUT/tests_$tier.log"
}

sweep() {
  [ "${WITH_TESTS:-0}" = 1 ] && { tests & }
  mkdir -p "$RUNS"
  [ -f .gpu_runs/runs.tgz ] && tar xzf .gpu_runs/runs.tgz -C "$(dirname "$RUNS")"
  for args in "$@"; do
    left=$((end - SECONDS)); [ "$left" -gt 20 ] || break
    echo "== python sweeps/run.py -m $args (${left} s left)" | tee -a "$OUT/sweep.log"
    timeout "$left" python3 sweeps/run.py -m $args out="$RUNS" progress=false 2>&1 | tee -a "$OUT/sweep.log"
  done
  tar czf "$OUT/runs.tgz" -C "$(dirname "$RUNS")" "$(basename "$RUNS")"
  wait
}

study() {
  local name=$1; shift
  mkdir -p "$RUNS"
  [ -f ".gpu_runs/$name.tgz" ] && tar xzf ".gpu_runs/$name.tgz" -C "$RUNS"
  for args in "$@"; do
    left=$((end - SECONDS)); [ "$left" -gt 20 ] || break
    echo "== python sweeps/mi_study.py $args --out $RUNS/$name (${left} s left)" | tee -a "$OUT/$name.log"
    timeout "$left" python3 sweeps/mi_study.py $args --out "$RUNS/$name" 2>&1 | tee -a "$OUT/$name.log"
  done
  # mi_study prunes the kept checkpoints of its own runs after each of its lines (never a run it did
  # not make); one a timeout stopped between a run's end and that pruning is pruned by the next call
  tar czf "$OUT/$name.tgz" -C "$RUNS" "$name"
  ls -la "$OUT"
}

stage() {
  [ -f .warp/SHA256SUMS ] || { echo "stage: no .warp/SHA256SUMS here: carry it with the parts (sweeps/stage_warp.sh)"; return 2; }
  mkdir -p /tmp/stage /tmp/site && cp .warp/SHA256SUMS /tmp/stage/ && cp .warp/part-* /tmp/stage/ 2>/dev/null
  local missing
  missing=$(cd /tmp/stage && awk '{print $2}' SHA256SUMS | while read -r f; do [ -f "$f" ] || printf '%s ' "$f"; done)
  if [ -n "$missing" ]; then echo "stage: kept $(cd /tmp/stage && ls part-* | tr '\n' ' ')- still to carry: $missing"; return 3; fi
  (cd /tmp/stage && sha256sum --quiet -c SHA256SUMS) || { echo "stage: a part differs from SHA256SUMS (stage them again)"; return 1; }
  cat /tmp/stage/part-* | xz -d | tar -x -C /tmp/site && touch /tmp/site/.installed && rm -f /tmp/stage/part-* \
    && echo "stage: unpacked into /tmp/site" | tee -a "$OUT/gpu.txt"
}

warp() {
  python3 -c "import warp, mujoco_warp; print('warp-lang', warp.__version__, 'mujoco-warp', mujoco_warp.__version__)" 2>&1 \
    | tee -a "$OUT/gpu.txt"
  mkdir -p "$OUT/warp"
  timeout "$((end - SECONDS))" python3 sweeps/bench.py --physics jax,warp --seeds 10 --skip em,fused --repeats 3 \
    --out "$OUT/warp" ${WARP_BENCH_ARGS:-} 2>&1 | tee "$OUT/warp.log"
}

startup() {
  mkdir -p "$OUT/startup"
  local physics=jax
  python3 -c "import warp, mujoco_warp" 2>/dev/null && physics="jax warp"
  for i in $(seq "${STARTUP_REPEATS:-2}"); do
    for p in $physics; do
      left=$((end - SECONDS)); [ "$left" -gt 60 ] || break 2
      timeout "$left" python3 sweeps/bench_default_run.py --out "$OUT/startup" \
        --run task=viapoint batch=4096 iterations=100 physics=$p ${DEFAULT_RUN_ARGS:-} 2>&1 | tee -a "$OUT/startup.log"
    done
  done
}

physics() {
  mkdir -p "$OUT/physics"
  # the tasks' own substeps, then one physics step per control step, then the profile of a step
  # alone (last: jax.profiler needs CUPTI, which a host may lack, and the rows before are written)
  for args in "--K 4096,65536 --iter-K 4096 --skip cpu,em,fused" "--K 4096,65536 --iter-K 4096 --skip cpu,em,fused --substeps 1" \
              "--skip cpu,mjx,iteration,em --profile-K 4096"; do
    left=$((end - SECONDS)); [ "$left" -gt 60 ] || break
    timeout "$left" python3 sweeps/bench.py --tasks viapoint,reach7 --repeats 3 $args --out "$OUT/physics" ${PHYSICS_ARGS:-} \
      2>&1 | tee -a "$OUT/physics.log"
  done
}

share() {
  timeout "$((end - SECONDS))" python3 sweeps/mi_study.py ${SHARE_ARGS:---part fixed10 --configs compared --batch 4096} \
    --out /tmp/share_runs 2>&1 | tee "$OUT/share.log"
}

precision() {
  timeout "$((end - SECONDS))" python3 sweeps/precision.py --out "$OUT/precision.md" ${PRECISION_ARGS:-} 2>&1 | tee "$OUT/precision.log"
}

maps() {
  for spec in viapoint:40 multi_viapoint:40 viapoint_switch100:130; do
    left=$((end - SECONDS)); [ "$left" -gt 20 ] || break
    timeout "$left" python3 sweeps/relevance_map.py --task "${spec%%:*}" --iterations "${spec##*:}" --batch "${MAP_BATCH:-4096}" \
      --memory test --out "$OUT/relevance-${spec%%:*}-k${MAP_BATCH:-4096}.png" 2>&1 | tee -a "$OUT/maps.log"
  done
}

what=${1:-bench}
shift || true
case "$what" in
  bench) bench ;;
  sweep) sweep "$@" ;;
  all) bench; sweep "$@" ;;
  speed) speed ;;
  tests) tests; cat "$OUT/tests_cpu.log" ;;
  study) study "$@" ;;
  suite) suite ;;
  install) ;;
  precision) precision ;;
  maps) maps ;;
  stage) stage ;;
  warp) warp ;;
  startup) startup ;;
  physics) physics ;;
  share) share ;;
  *) echo "usage: gpu_session.sh bench | sweep ARGS... | all ARGS... | speed | tests | suite | install | precision | maps | study NAME ARGS... | stage | warp | startup | physics | share" >&2; exit 2 ;;
esac
