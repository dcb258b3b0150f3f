#!/usr/bin/env bash
# What an offline GPU host needs to run this project with physics=warp, cut into parts that fit
# one device call each. Run on a machine with registry access, from the project root:
#   bash sweeps/stage_warp.sh                 # -> .warp/part-00 .. part-NN and .warp/SHA256SUMS
#   bash sweeps/stage_warp.sh --no-warp       # the project's dependencies alone (MJX, Brax, Hydra, evosax, ...):
#                                             # what every mode but `warp` needs, about 8 MB as tar.xz
# --no-warp is the way to a host's first call now that the tracked tree (about 50 MB, mostly
# results/) leaves no room for fetch_wheels.sh's .whl (about 20 MB of wheels) in one 64 MiB call.
# On 2026-12-25 results/ reached about 68 MB of tracked files, more than a call carries; the Panda
# runs of that day were made from a checkout without the roots' archives and tables (about 9.5 MB
# tracked), what came back copied into results/ after. Since the roots' CSV copies left results/
# (one table per root, the same day) the tree is about 48 MB: a call has room for a ~14 MB part.
# The GPU panda tasks also need gymnasium-robotics' wheel (26 MB) beside the dependencies.
# Why parts: a device call carries at most 64 MiB, the working tree included, and warp-lang's
# wheel alone is ~150 MB (its warp.so is 298 MB, ~78 MB under xz). So the payload goes over
# several calls, back to back, each started within the time a machine stays warm after the one
# before (about 30 s), since a machine that goes idle is handed back with what it stored:
#   each call but the last:  carry [".warp/part-<i>", ".warp/SHA256SUMS"];  bash sweeps/gpu_session.sh stage
#   the last call:           carry [".warp/part-<N>", ".warp/SHA256SUMS"];  bash sweeps/gpu_session.sh stage && ...
# `stage` keeps each part in /tmp/stage and, once all are there (checked against SHA256SUMS),
# unpacks the payload into /tmp/site, where every later mode of gpu_session.sh finds it.
# The payload is one tar.xz of an installed tree (Python 3.12, manylinux x86_64): the project's
# dependencies as sweeps/fetch_wheels.sh pins them plus warp-lang and mujoco-warp (pyproject's
# warp extra), unpacked, without what the GPU host does not import: Warp's CPU backend
# (warp/bin/warp-clang.so, 69 MB: there Warp runs on CUDA), Warp's examples and tests, MuJoCo
# Warp's and MJX's tests and test data. BUDGET (bytes per part) defaults to 64 MiB less the
# tracked tree (`git ls-files`, as it is when this runs) less MARGIN (default 2 MiB).
set -euo pipefail
WARP=("warp-lang==1.18.0" "mujoco-warp==4.0.0")  # pyproject.toml's warp extra
case "${1:-}" in
  --no-warp) WARP=() ;;
  "") ;;
  *) echo "usage: bash sweeps/stage_warp.sh [--no-warp]: $1 is not an option" >&2; exit 2 ;;
esac
tree=$(git ls-files -z | xargs -0 stat -c %s 2>/dev/null | awk '{s += $1} END {print s}')
budget=${BUDGET:-$((64 * 1024 * 1024 - tree - ${MARGIN:-2097152}))}
[ "$budget" -gt 1000000 ] || { echo "the tracked tree ($tree bytes) leaves no room in a 64 MiB call: set BUDGET to the bytes a call carries beside the tree that travels with it" >&2; exit 1; }
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
root=$PWD
(cd "$tmp" && bash "$root/sweeps/fetch_wheels.sh" "${WARP[@]}" > /dev/null)  # into $tmp/.whl: ./.whl stays as it was
python3 -m pip install -q --no-index --no-deps --no-compile --target "$tmp/site" --python-version 3.12 \
  --implementation cp --platform manylinux_2_28_x86_64 --only-binary=:all: "$tmp"/.whl/*.whl
# Nor what a headless GPU host never imports: MuJoCo's viewer app (mujoco/studio, its web build),
# the OpenGL bindings and GLFW (import mujoco and every GPU mode run without them; rendering on
# such a host refuses in one line, as it does wherever OpenGL is missing) and MuJoCo's docs.
(cd "$tmp/site" && rm -rf warp/bin/warp-clang.so warp/examples warp/tests mujoco_warp/test_data \
  mujoco/mjx/test_data mujoco/mjx/integration_test bin mujoco/studio mujoco_studio_wasm OpenGL glfw mujoco/doc \
  && find . -name '*_test.py' -delete)
tar -C "$tmp/site" -cf - . | xz -T0 -9 > "$tmp/payload.tar.xz"
rm -rf .warp && mkdir -p .warp
split -b "$budget" -d -a 2 "$tmp/payload.tar.xz" .warp/part-
(cd .warp && sha256sum part-* > SHA256SUMS)
n=$(ls .warp/part-* | wc -l)
echo "payload $(stat -c %s "$tmp/payload.tar.xz") bytes in $n parts of at most $budget bytes (tracked tree: $tree bytes):"
ls -l .warp
echo "device calls, back to back:"
for p in .warp/part-*; do
  echo "  carry [\"$p\", \".warp/SHA256SUMS\"]: bash sweeps/gpu_session.sh stage"
done
