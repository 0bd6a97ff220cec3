#!/usr/bin/env bash
# Quick start, command 1: set up, build, run the main job.
# Until an agent lands, the main job renders an episode of SafetyPointGoal1:
# camera frames, top-down views and contact sheets under runs/render-demo/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build -j2 --target pig_cli
out=runs/render-demo
rm -rf "$out"
./build/tools/pig render --task SafetyPointGoal1 --seed 0 --steps 200 --policy scripted --out "$out"
echo "demo: wrote $out (see contact_camera.png and contact_topdown.png)"
