#!/usr/bin/env bash
# Quick start, command 2: set up, build and run every test (ctest), in three trees.
#
#   build-asan/   clang, ASan + UBSan, assertions on (no NDEBUG: Eigen's index
#                 checks and PIG_CHECKED_TENSORS, core/tensor.hpp): the layer-level
#                 areas (core, kernels, nn, conv, dist, agent, train, env, camera).
#   build-clang/  clang: the compositions, world models and agents (compose, model,
#                 pig), the pig tool and its smoke tests, and the examples.
#   build-test/   g++, the default toolchain: the package and compile-fail tests, and
#                 core, kernels, dist, agent, env and camera again, whose zero-malloc
#                 checks need the plain allocator.
#
# Every tree compiles its tests at -O1 (tests/CMakeLists.txt) and links pig::compiled,
# which compiles the hand-written kernels once per tree instead of in every unit
# (under ASan they dominated the compile of a unit that multiplies). Compile time is
# what counts on 2 cores: the whole suite runs in about a minute. clang compiles the
# model-level units 1.3-2x faster than g++ and ASan costs it ~1.8x, hence the split
# (docs/perf-log.md has the measurements). Where an area's files share models or env
# code, the area compiles as one unity unit (PIG_TEST_UNITY_AREAS), and so do the
# tool's method units (PIG_CLI_UNITY); the tool carries only the Tiny models its
# smoke tests run (PIG_CLI_TINY_ONLY, PIG_CLI_TINY_METHODS). No benches here: speed
# is measured in build/ (-O3 -march=native).
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh --tests
clang=$(command -v clang++ || command -v g++)
o1=(-DCMAKE_BUILD_TYPE=Release "-DCMAKE_CXX_FLAGS_RELEASE=-O1 -DNDEBUG" -DPIG_BUILD_BENCH=OFF)
cmake -S . -B build-asan -G Ninja -DCMAKE_CXX_COMPILER="$clang" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-g1" -DPIG_SANITIZE=ON -DPIG_BUILD_BENCH=OFF -DPIG_BUILD_TOOLS=OFF \
  -DPIG_BUILD_EXAMPLES=OFF "-DPIG_TEST_AREAS=core;kernels;nn;conv;dist;agent;train;env;camera" \
  "-DPIG_TEST_UNITY_AREAS=env;camera"
cmake -S . -B build-clang -G Ninja -DCMAKE_CXX_COMPILER="$clang" "${o1[@]}" -DPIG_NATIVE=OFF -DPIG_CLI_TINY_ONLY=ON \
  -DPIG_CLI_UNITY=ON "-DPIG_CLI_TINY_METHODS=pigdreamer;safedreamer;scaffolder" "-DPIG_TEST_AREAS=compose;model;pig" \
  "-DPIG_TEST_UNITY_AREAS=model;pig"
cmake -S . -B build-test -G Ninja "${o1[@]}" -DPIG_BUILD_TOOLS=OFF -DPIG_BUILD_EXAMPLES=OFF \
  "-DPIG_TEST_AREAS=core;kernels;dist;agent;env;camera;compile_fail;package" "-DPIG_TEST_UNITY_AREAS=env;camera"
# The three builds share the two cores, so each one's last long units overlap the others'.
trees=(build-asan build-clang build-test)
pids=()
for tree in "${trees[@]}"; do
  cmake --build "$tree" -j2 > "$tree/build.log" 2>&1 &
  pids+=($!)
done
# Progress: one line a minute with each tree's last [done/total] ninja step.
(
  while sleep 60; do
    line="test: building"
    for tree in "${trees[@]}"; do
      step=$(grep -o '^\[[0-9]*/[0-9]*\]' "$tree/build.log" 2>/dev/null | tail -1 || true)
      line+="  $tree ${step:-[starting]}"
    done
    echo "$line"
  done
) &
monitor=$!
failed=0
for i in "${!trees[@]}"; do
  if wait "${pids[$i]}"; then
    echo "test: ${trees[$i]} built (log: ${trees[$i]}/build.log)"
  else
    cat "${trees[$i]}/build.log"
    echo "test: building ${trees[$i]} failed"
    failed=1
  fi
done
kill "$monitor" 2>/dev/null || true
[ "$failed" -eq 0 ]
ctest --test-dir build-test --output-on-failure -j2
ctest --test-dir build-clang --output-on-failure -j2
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  ctest --test-dir build-asan --output-on-failure -j2
