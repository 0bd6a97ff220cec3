#!/usr/bin/env bash
# Quick start, command 2: set up, build, run every test (ctest).
#
# Builds in build-test/, apart from the demo's build/: the tests compile at -O1
# (tests/CMakeLists.txt), and the CLI, examples and benches they smoke-test at
# -O1 without -march=native, the CLI with only the Tiny models its smoke tests
# run (PIG_CLI_TINY_ONLY), which halves their compile time on 2 cores. Speed
# is measured in build/ (PIG_NATIVE, -O3 -march=native), never here.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh
cmake -S . -B build-test -G Ninja -DCMAKE_BUILD_TYPE=Release -DPIG_NATIVE=OFF "-DCMAKE_CXX_FLAGS_RELEASE=-O1 -DNDEBUG" \
  -DPIG_CLI_TINY_ONLY=ON
cmake --build build-test -j2
ctest --test-dir build-test --output-on-failure -j2
