#!/usr/bin/env bash
# Quick start, command 1: set up, build, run the main job.
#
# The main job trains SafeDreamer (algo.md §1-5, §10) on SafetyPointGoal1 with the
# small preset on lidar observations for 10000 env steps (the first 4096 are the
# random-policy prefill of B*T = 1024 records, then 0.5 updates per policy step at
# the paper's train ratio 512: ~740 world-model + actor-critic updates),
# evaluating 5 episodes every 1000 env steps; then evaluates the final
# checkpoint, plots the evaluation return and cost into runs/demo/curves.png and
# renders an episode's camera and top-down frames into runs/render-demo/.
# About 6-7 minutes of training on 2 idle cores (~2 updates/s; slower when the
# machine is shared); PIG_DEMO_STEPS overrides the step count.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build -j2 --target pig_cli
pig=./build/tools/pig
steps=${PIG_DEMO_STEPS:-10000}

out=runs/demo
rm -rf "$out"
start=$(date +%s)
$pig train --method safedreamer --task SafetyPointGoal1 --preset small --obs lidar --steps "$steps" --seed 0 \
  --eval-every 1000 --eval-episodes 5 --log-every 200 --checkpoint-every 0 --cost-limit 2 --out "$out"
$pig eval --run "$out" --episodes 5 --seed 1
$pig plot "$out" --out "$out/curves.png" --cost-limit 2 --title "SafeDreamer, SafetyPointGoal1, small lidar"
echo "demo: training, eval and plot took $(( $(date +%s) - start )) s"

render=runs/render-demo
rm -rf "$render"
$pig render --task SafetyPointGoal1 --seed 0 --steps 200 --policy scripted --out "$render"
echo "demo: wrote $out (metrics.jsonl, checkpoint.bin, curves.png) and $render (contact_camera.png, contact_topdown.png)"
