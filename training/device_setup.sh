#!/usr/bin/env bash
# Source on an offline GPU machine that has torch, numpy, scipy, numba but not the simulation stack:
# installs the packages carried in .whl/ (mujoco + mujoco-core, foxglove-sdk, mcap, trimesh, tqdm,
# threadpoolctl, scikit-fmm; mujoco imports without glfw/pyopengl, which only its viewer needs) into /tmp/site, choosing the wheels that match this
# Python from .whl/ (pip --find-links), and puts /tmp/site and the repository on PYTHONPATH.
# scikit-fmm comes as a wheel for cp311 and as its sdist, built here with the carried meson-python
# and ninja when no wheel matches.
pkgs="mujoco mujoco-core foxglove-sdk mcap trimesh tqdm threadpoolctl"
python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site \
  --find-links .whl $pkgs
if ! python3 -m pip install -q --no-index --no-deps --no-cache-dir --only-binary=:all: --target /tmp/site \
    --find-links .whl scikit-fmm 2>/dev/null; then
  python3 -m pip install -q --no-index --no-deps --target /tmp/build --find-links .whl \
    meson-python meson pyproject-metadata packaging ninja
  PATH="/tmp/build/bin:$PATH" PYTHONPATH=/tmp/build python3 -m pip install -q --no-index --no-deps \
    --no-build-isolation --no-cache-dir --target /tmp/site .whl/scikit_fmm-*.tar.gz
fi
export PYTHONPATH="/tmp/site:$PWD"
