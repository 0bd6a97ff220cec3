#!/usr/bin/env bash
# Quick start, command 2: set up, build and run every test (ctest), in two trees.
#
#   build-asan/  the layer-level areas (core, nn, conv, dist, agent, train, env,
#                camera): the runtime-indexed and memory-managing code, built with
#                clang under AddressSanitizer + UndefinedBehaviorSanitizer.
#   build-test/  the compositions, world models, agents, CLI, examples and the
#                package test (compose, model, pig, plus core, dist, agent, env and
#                camera again, whose zero-malloc checks need the plain allocator),
#                plain g++.
#
# Both compile the tests at -O1 (tests/CMakeLists.txt): the suite runs in well under
# a minute, so compile time is what counts on 2 cores, and the split keeps every
# test unit compiled once (ASan+UBSan under g++ compiles these templates ~3x slower
# than plain, under clang ~1.8x). The tool is built with only the Tiny models of the
# methods its smoke tests run (PIG_CLI_TINY_ONLY, PIG_CLI_TINY_METHODS); benches are
# not built here. Speed is measured in build/ (-O3 -march=native), never here.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh --tests
san_cxx=$(command -v clang++ || command -v g++)
cmake -S . -B build-asan -G Ninja -DCMAKE_CXX_COMPILER="$san_cxx" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-g1 -DNDEBUG" -DPIG_SANITIZE=ON -DPIG_BUILD_BENCH=OFF -DPIG_BUILD_TOOLS=OFF \
  -DPIG_BUILD_EXAMPLES=OFF "-DPIG_TEST_AREAS=core;nn;conv;dist;agent;train;env;camera"
cmake -S . -B build-test -G Ninja -DCMAKE_BUILD_TYPE=Release -DPIG_NATIVE=OFF "-DCMAKE_CXX_FLAGS_RELEASE=-O1 -DNDEBUG" \
  -DPIG_BUILD_BENCH=OFF -DPIG_CLI_TINY_ONLY=ON "-DPIG_CLI_TINY_METHODS=pigdreamer;safedreamer;scaffolder" \
  "-DPIG_TEST_AREAS=core;compose;dist;model;agent;pig;env;camera"
# The two builds share the two cores, so each one's last long units overlap the other's.
cmake --build build-asan -j2 > build-asan/build.log 2>&1 &
san_pid=$!
if ! cmake --build build-test -j2; then
  wait "$san_pid" || true
  exit 1
fi
if ! wait "$san_pid"; then
  cat build-asan/build.log
  exit 1
fi
echo "test: sanitizer build done (log: build-asan/build.log)"
ctest --test-dir build-test --output-on-failure -j2
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  ctest --test-dir build-asan --output-on-failure -j2
