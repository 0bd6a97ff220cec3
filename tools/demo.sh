#!/usr/bin/env bash
# Quick start, command 1: set up, build, run the main job.
#
# The main job trains PIGDreamer (algo.md §7: naive RSSM on the 64x64 camera,
# privileged RSSM on the privileged vector, oracle alignment, heads and critics on
# both states, Twisted Imagination, augmented Lagrangian) on SafetyPointGoal1 with
# the small preset for ${PIG_DEMO_STEPS:-6000} env steps: the first 4096 are the
# random-policy prefill of B*T = 1024 records, then 0.5 updates per policy step
# at the paper's train ratio 512 (~240 updates for 6000 steps, their products on
# every core: pig train --threads defaults to all), evaluating 3
# episodes every 2000 env steps, with a live progress line. Then it evaluates the
# final checkpoint, plots runs/demo/curves.png, exports the deployed controller
# (encoder, naive RSSM, actor) to runs/demo/policy.bin, drives the environment
# with that file from the camera alone (latency percentiles), and
# renders an episode's camera and top-down frames into runs/render-demo/.
# A short demo, not a learning run: docs/results/ holds those.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh
# The tool with the one model the main job trains (PIGDreamer, small, pixels):
# the full tool (every method and preset, `cmake --build build`) compiles for
# many times longer. The kernels come compiled once (pig::compiled).
cmake -S . -B build-demo -G Ninja -DCMAKE_BUILD_TYPE=Release -DPIG_BUILD_TESTS=OFF -DPIG_BUILD_BENCH=OFF \
  -DPIG_CLI_SMALL_METHODS=pigdreamer -DPIG_CLI_TINY_METHODS=
cmake --build build-demo -j2 --target pig_cli example_env_controller_closed_loop
pig=./build-demo/tools/pig
steps=${PIG_DEMO_STEPS:-6000}

out=runs/demo
rm -rf "$out"
start=$(date +%s)
$pig train --method pigdreamer --task SafetyPointGoal1 --preset small --obs pixels --steps "$steps" --seed 0 \
  --eval-every 2000 --eval-episodes 3 --log-every 500 --checkpoint-every 0 --out "$out"
$pig eval --run "$out" --episodes 3 --seed 1
$pig plot "$out" --out "$out/curves.png" --title "PIGDreamer, SafetyPointGoal1, small pixels (demo)"
$pig export --run "$out" --out "$out/policy.bin"
./build-demo/examples/example_env_controller_closed_loop "$out/policy.bin" SafetyPointGoal1 2 small
echo "demo: training, eval, plot, export and the closed loop took $(( $(date +%s) - start )) s"

render=runs/render-demo
rm -rf "$render"
$pig render --task SafetyPointGoal1 --seed 0 --steps 200 --policy scripted --out "$render"
echo "demo: wrote $out (metrics.jsonl, checkpoint.bin, curves.png, policy.bin) and $render (contact_camera.png, contact_topdown.png)"
