#!/usr/bin/env bash
# Source on an offline GPU machine that has torch, numpy, scipy, numba but not the simulation stack:
# installs the packages carried in .whl/ (mujoco + mujoco-core, foxglove-sdk, mcap, trimesh, tqdm,
# threadpoolctl, scikit-fmm, and fast-simplification, which `sim.eval` imports through scenes.scans;
# mujoco imports without glfw/pyopengl, which only its viewer needs) into /tmp/site, choosing the
# wheels that match this Python from .whl/ (pip --find-links), and puts /tmp/site and the
# repository on PYTHONPATH.
# scikit-fmm has no wheel for the device's Python 3.12 on the index: carry one built here,
#   /root/.pyenv/versions/3.12.1/bin/python -m pip wheel --no-deps -w .whl scikit-fmm==2025.6.23
# (its extensions need only glibc 2.14 and libstdc++ of GCC 5), which saves carrying the sdist
# and its build tools (meson, ninja: 2 MB) under the 64 MiB limit.
pkgs="mujoco mujoco-core foxglove-sdk mcap trimesh tqdm threadpoolctl scikit-fmm fast-simplification"
python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site \
  --find-links .whl $pkgs
export PYTHONPATH="/tmp/site:$PWD"
