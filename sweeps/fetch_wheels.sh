#!/usr/bin/env bash
# Wheels of what an offline GPU host (Python 3.12 with a CUDA JAX already installed) lacks to run
# this project: MuJoCo, MJX, Brax, Hydra, evosax and their small dependencies, into ./.whl.
#   bash sweeps/fetch_wheels.sh            # on a machine with internet access, from the project root
# Carry .whl to the host, then before Python:
#   python3 -m pip install -q --no-index --no-deps --target /tmp/site .whl/*.whl && export PYTHONPATH=/tmp/site:$PWD
# The pins are pyproject.toml's. A host with internet access needs none of this: pip install -e ".[cuda]".
set -euo pipefail
mkdir -p .whl
plat=(--platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64 --platform manylinux_2_17_x86_64
      --platform manylinux2014_x86_64 --platform manylinux1_x86_64)
python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp "${plat[@]}" -d .whl \
  mujoco==4.0.1 mujoco-core==4.0.1 mujoco-studio==4.0.1 mujoco-studio-wasm==4.0.1 mujoco-mjx==3.17.0 \
  glfw pyopengl trimesh websockets brax==0.14.2 jaxopt ml-collections tensorboardx flask flask-cors \
  hydra-core==1.3.8 'omegaconf<2.4' evosax==0.3.2 dotmap==1.3.30 filelock hydra-joblib-launcher==1.2.0 "$@"
# antlr4-python3-runtime 4.9.3 (Hydra's parser) exists only as a source archive: build its wheel.
python3 -m pip wheel -q --no-deps -w .whl antlr4-python3-runtime==4.9.3
du -sh .whl
