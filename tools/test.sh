#!/usr/bin/env bash
# Quick start, command 2: set up, build and run every test (ctest), in three trees.
#
#   build-asan/   clang, ASan + UBSan: the layer-level areas (core, nn, conv, dist,
#                 agent, train, env, camera), the runtime-indexed and memory-managing code.
#   build-clang/  clang: the compositions, world models and agents (compose, model, pig),
#                 the pig tool and its smoke tests, and the examples.
#   build-test/   g++, the default toolchain: the package and compile-fail tests, and
#                 core, dist, agent, env and camera again, whose zero-malloc checks need
#                 the plain allocator.
#
# Every tree compiles its tests at -O1 (tests/CMakeLists.txt): the whole suite runs in
# about a minute, so compile time is what counts on 2 cores. Measured on a 2-core
# machine: ASan+UBSan makes g++ ~3x slower on these templates and clang ~1.8x, and
# clang compiles the model-level units 1.3-2x faster than g++ (the Tiny Scaffolder unit
# of the tool: 156 s against 276 s), hence the split; g++ builds the tool and the
# examples in build/ (the README's command 1). -O0 does not pay: clang compiles
# test_pig_agent.cpp in 145 s there against 267 s at -O1, but the model-level tree's
# tests then run 249 s against 8 s. The tool carries only the Tiny models of the
# methods its smoke tests run (PIG_CLI_TINY_ONLY, PIG_CLI_TINY_METHODS); benches are
# not built here. Where an area's files share models or env code, the area compiles
# as one unity unit (PIG_TEST_UNITY_AREAS: model, pig, env, camera; measurements in
# tests/CMakeLists.txt), and so do the tool's method units (PIG_CLI_UNITY: the tool
# builds in 246 s against 427 s on one core). A fresh clone's run of this script on a
# 2-core machine: 2183 s before the unity units, 1425 s with the tests' ones, 1197 s
# with the tool's too.
# Speed is measured in build/ (-O3 -march=native), never here.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh --tests
clang=$(command -v clang++ || command -v g++)
o1=(-DCMAKE_BUILD_TYPE=Release "-DCMAKE_CXX_FLAGS_RELEASE=-O1 -DNDEBUG" -DPIG_BUILD_BENCH=OFF)
cmake -S . -B build-asan -G Ninja -DCMAKE_CXX_COMPILER="$clang" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-g1 -DNDEBUG" -DPIG_SANITIZE=ON -DPIG_BUILD_BENCH=OFF -DPIG_BUILD_TOOLS=OFF \
  -DPIG_BUILD_EXAMPLES=OFF "-DPIG_TEST_AREAS=core;nn;conv;dist;agent;train;env;camera" \
  "-DPIG_TEST_UNITY_AREAS=env;camera"
cmake -S . -B build-clang -G Ninja -DCMAKE_CXX_COMPILER="$clang" "${o1[@]}" -DPIG_NATIVE=OFF -DPIG_CLI_TINY_ONLY=ON \
  -DPIG_CLI_UNITY=ON "-DPIG_CLI_TINY_METHODS=pigdreamer;safedreamer;scaffolder" "-DPIG_TEST_AREAS=compose;model;pig" \
  "-DPIG_TEST_UNITY_AREAS=model;pig"
cmake -S . -B build-test -G Ninja "${o1[@]}" -DPIG_BUILD_TOOLS=OFF -DPIG_BUILD_EXAMPLES=OFF \
  "-DPIG_TEST_AREAS=core;dist;agent;env;camera;compile_fail;package" "-DPIG_TEST_UNITY_AREAS=env;camera"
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
