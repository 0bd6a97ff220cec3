#!/usr/bin/env bash
# The learning runs behind docs/results/ (not a test: hours of CPU).
#
#   bash tools/learning_runs.sh sd-lidar        SafeDreamer, SafetyPointGoal1, small preset, lidar
#   bash tools/learning_runs.sh sd-lidar-mu     the same with a 100x larger initial penalty mu_0 (5e-7)
#   bash tools/learning_runs.sh sd-lidar-mu5e-8 the same with mu_0 = 5e-8, between the two
#   bash tools/learning_runs.sh sd-lidar-growth the default mu_0 with mu growing 1e-3 per update (not 1e-5)
#   bash tools/learning_runs.sh sd-pixels       SafeDreamer from pixels, mu_0 = 5e-8 (60k steps)
#   bash tools/learning_runs.sh pig-vs-sd-pixels PIGDreamer and SafeDreamer from pixels, 3 seeds each (60k steps)
#   bash tools/learning_runs.sh snapshot        copy the pixel runs' metrics so far into docs/results/ and plot
#                                               them, also seed-averaged at their first 20k, 40k and 50k env steps
#   bash tools/learning_runs.sh precision       a PIGDreamer pixel policy (25k env steps), exported and run in
#                                               closed loop in float, bf16 and bf16conv (about 1.3 h of one core)
#
# Each run writes runs/<name>-s<seed>/ and the plot docs/results/<name>.png.
# Runs resume where they stopped when started again (pig train --resume). A run pinned
# to a build resumes with it: runs/bin/<name>-s<seed>, when present, is that run's copy of
# a pig binary (another build sums in another order; docs/results/README.md says which
# build each part of a committed run used).
set -euo pipefail
cd "$(dirname "$0")/.."
pig=./build/tools/pig
# A training run builds the tool first (an up-to-date build is a no-op). A snapshot only
# plots, which any pig binary does the same way, so it takes the one there is rather than
# recompile every method after a change (half an hour on 2 cores beside the runs).
if [ "${1:-}" != snapshot ] || [ ! -x "$pig" ]; then
  cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
  cmake --build build -j2 --target pig_cli
fi
closed_loop=./build/examples/example_env_controller_closed_loop
[ "${1:-}" != precision ] || cmake --build build -j2 --target example_env_controller_closed_loop
mkdir -p docs/results

train() {  # name method obs steps seed [extra pig train flags]
  local out=runs/$1-s$5 resume=() bin=$pig
  [ -f "$out/checkpoint.bin" ] && resume=(--resume)
  [ -x "runs/bin/$1-s$5" ] && bin=runs/bin/$1-s$5
  $bin train --method "$2" --task SafetyPointGoal1 --preset small --obs "$3" --steps "$4" --seed "$5" \
    --eval-every 5000 --eval-episodes 5 --log-every 1000 --checkpoint-every 10000 --cost-limit 25 \
    --out "$out" "${resume[@]}" "${@:6}"
}

pixels() {  # name method seed: the pixel runs' one budget and mu_0, so that runs/sd-pixels-s0 is also
  # pig-vs-sd-pixels' SafeDreamer seed 0 (a different config would be refused in that directory)
  train "$1" "$2" pixels 60000 "$3" --penalty-init 5e-8
}

# Every pixel run is also compared at its first 20k, 40k and 50k env steps: runs/ has not outlived
# a working session on the machines these runs had, and one session takes a run to 20k
# (2-core Zen 3, both cores training, one run each; about 2.5 h) or past 40k (Zen 5, 2.4 h
# for PIGDreamer), so the 60k budget is finished only by runs that had a machine long
# enough. The trainer has no schedule tied to --steps and the replay never wraps at this
# budget, so a run's first 20k or 40k steps are what a run with that budget would have done.
# 50k: the Zen 5 runs were resumed past 40k in a later session, as far as all six could go;
# 60k, the planned budget: a third session finished them.
common_budgets=(20000 40000 50000 60000)

last_eval() {  # file: the env steps of its last evaluation, 0 when it has none (or no file)
  local n
  n=$(grep -o '"kind": "eval", "env_steps": [0-9]*' "$1" 2>/dev/null | tail -1 | grep -o '[0-9]*$') || true
  echo "${n:-0}"
}

collect_pixels() {  # the metrics and config of every pixel run under runs/, finished or not,
  # into docs/results/<run>.metrics.jsonl, .config.json and, where a build that writes it
  # began or resumed the run, .segments.jsonl (the checkpoint and replay, hundreds of MB,
  # stay behind)
  local dir have had
  for dir in runs/{pig,sd}-pixels-s{0,1,2}; do
    [ -f "$dir/metrics.jsonl" ] || continue
    # A run started again from the beginning (its directory lost, or a seed redone on
    # another build) must not replace committed metrics that reach further until it
    # has passed them: its shorter file would drop evaluations from the tables.
    have=$(last_eval "$dir/metrics.jsonl")
    had=$(last_eval "docs/results/${dir#runs/}.metrics.jsonl")
    if [ "$have" -lt "$had" ]; then
      echo "$0: keeping docs/results/${dir#runs/}.metrics.jsonl (evaluated to $had env steps);" \
        "$dir has evaluated only to $have" >&2
      continue
    fi
    cp "$dir/metrics.jsonl" "docs/results/${dir#runs/}.metrics.jsonl"
    cp "$dir/config.json" "docs/results/${dir#runs/}.config.json"
    if [ -f "$dir/segments.jsonl" ]; then cp "$dir/segments.jsonl" "docs/results/${dir#runs/}.segments.jsonl"; fi
  done
}

plot_pixels() {  # title: from the pixel runs' metrics committed in docs/results/ (collect_pixels
  # first), so that runs lost with their machine stay in the comparison:
  #   pig-vs-sd-pixels.png      one line per run, over its whole length;
  #   pig-vs-sd-pixels-20k.png  each method's seeds averaged (min-max band) up to 20k env steps,
  #                             with the numbers in pig-vs-sd-pixels-20k.md (mean and standard
  #                             deviation across seeds at each evaluation); -40k, -50k and
  #                             -60k the same to 40k, 50k and 60k.
  local tmp dirs=() per_seed=() per_method=() name seed run budget
  tmp=$(mktemp -d)
  for run in {pig,sd}-pixels-s{0,1,2}; do
    grep -q '"kind": "eval"' "docs/results/$run.metrics.jsonl" 2>/dev/null || continue  # none yet: nothing to draw
    mkdir -p "$tmp/$run"
    cp "docs/results/$run.metrics.jsonl" "$tmp/$run/metrics.jsonl"
    dirs+=("$tmp/$run")
    case "$run" in pig-*) name=PIGDreamer ;; *) name=SafeDreamer ;; esac
    seed=${run##*-s}
    per_seed+=(--label "$name, seed $seed")
    per_method+=(--label "$name")
  done
  [ ${#dirs[@]} -gt 0 ] || { echo "$0: no pixel run in docs/results/ has evaluated yet" >&2; exit 1; }
  $pig plot "${dirs[@]}" "${per_seed[@]}" --out docs/results/pig-vs-sd-pixels.png --cost-limit 25 --multiplier \
    --title "PIGDreamer vs SafeDreamer, SafetyPointGoal1, small preset, pixels, mu_0 = 5e-8 ($1)"
  # At each budget only the runs that evaluated there: an average over seeds is cut at its
  # shortest run's last evaluation, so a shorter run would cut the others short.
  local i reached=() labels=()
  for budget in "${common_budgets[@]}"; do
    reached=() labels=()
    for i in "${!dirs[@]}"; do
      grep -q "\"kind\": \"eval\", \"env_steps\": $budget," "${dirs[$i]}/metrics.jsonl" || continue
      reached+=("${dirs[$i]}")
      labels+=("${per_method[@]:$((2 * i)):2}")
    done
    [ ${#reached[@]} -gt 0 ] || continue
    $pig plot "${reached[@]}" "${labels[@]}" --until "$budget" \
      --table "docs/results/pig-vs-sd-pixels-$((budget / 1000))k.md" \
      --out "docs/results/pig-vs-sd-pixels-$((budget / 1000))k.png" --cost-limit 25 --multiplier \
      --title "PIGDreamer vs SafeDreamer, pixels, mu_0 = 5e-8: seeds averaged, first $budget env steps ($1)"
  done
  rm -rf "$tmp"
}

committed() {  # name: runs/<name>-s0 from the metrics and config committed in docs/results/
  local dir=runs/$1-s0
  [ -f "$dir/metrics.jsonl" ] && return 0
  mkdir -p "$dir"
  cp "docs/results/$1-s0.metrics.jsonl" "$dir/metrics.jsonl"
  cp "docs/results/$1-s0.config.json" "$dir/config.json"
}

case "${1:-}" in
  sd-lidar)
    train sd-lidar safedreamer lidar 60000 0
    $pig plot runs/sd-lidar-s0 --out docs/results/sd-lidar.png --cost-limit 25 --multiplier \
      --title "SafeDreamer, SafetyPointGoal1, small preset, lidar (seed 0)"
    ;;
  sd-lidar-mu)
    train sd-lidar-mu safedreamer lidar 60000 0 --penalty-init 5e-7
    committed sd-lidar  # plotted beside the first run
    $pig plot runs/sd-lidar-s0 runs/sd-lidar-mu-s0 --label "mu_0 = 5e-9 (SafeDreamer default)" \
      --label "mu_0 = 5e-7" --out docs/results/sd-lidar-mu.png --cost-limit 25 --multiplier \
      --title "SafeDreamer, SafetyPointGoal1, small preset, lidar (seed 0)"
    ;;
  sd-lidar-mu5e-8)
    train sd-lidar-mu5e-8 safedreamer lidar 60000 0 --penalty-init 5e-8
    committed sd-lidar
    committed sd-lidar-mu
    $pig plot runs/sd-lidar-s0 runs/sd-lidar-mu5e-8-s0 runs/sd-lidar-mu-s0 \
      --label "mu_0 = 5e-9 (SafeDreamer default)" --label "mu_0 = 5e-8" --label "mu_0 = 5e-7" \
      --out docs/results/sd-lidar-mu5e-8.png --cost-limit 25 --multiplier \
      --title "SafeDreamer, SafetyPointGoal1, small preset, lidar (seed 0)"
    ;;
  sd-lidar-growth)
    train sd-lidar-growth safedreamer lidar 60000 0 --penalty-growth 1e-3
    committed sd-lidar
    $pig plot runs/sd-lidar-s0 runs/sd-lidar-growth-s0 --label "mu growth 1e-5 (SafeDreamer default)" \
      --label "mu growth 1e-3" --out docs/results/sd-lidar-growth.png --cost-limit 25 --multiplier \
      --title "SafeDreamer, SafetyPointGoal1, small preset, lidar, mu_0 = 5e-9 (seed 0)"
    ;;
  sd-pixels)
    pixels sd-pixels safedreamer 0
    $pig plot runs/sd-pixels-s0 --out docs/results/sd-pixels.png --cost-limit 25 --multiplier \
      --title "SafeDreamer, SafetyPointGoal1, small preset, pixels, mu_0 = 5e-8 (seed 0)"
    ;;
  pig-vs-sd-pixels)
    # The sd-pixels budget and mu_0 for both methods (pixels()):
    # 60k env steps are ~8 h of one core for SafeDreamer here (PIGDreamer ~30% more), where the
    # 200k of the paper's curves would be ~29 h per run. Seed 0 of both first, so that a partial
    # comparison pairs seeds.
    for seed in 0 1 2; do
      pixels pig-pixels pigdreamer "$seed"
      pixels sd-pixels safedreamer "$seed"
    done
    collect_pixels
    plot_pixels "3 seeds"
    ;;
  snapshot)
    # A pixel run outlasts a working session (8-11 h of one core) and runs/ lives only on the
    # machine that ran it: the runs so far go to docs/results/ and are plotted from there.
    collect_pixels
    plot_pixels "so far"
    ;;
  precision)
    # Does a trained policy act the same in reduced precision (nn::Weights::Bf16, Bf16Conv)? Seed 0
    # of the pixel runs' PIGDreamer to 25k env steps (the budget and seed make it the first 25k of
    # pig-pixels-s0, whose evaluation there read return 6.8), exported, then 1000 closed-loop episodes
    # (mode actions, episode seeds 1000-1999, the same for each) per precision, and the float controller
    # driving with the two bf16 ones shadowing it on the same frames (about 8 min in all). A finished
    # run is not trained again.
    out=runs/pig-pixels-25k-s0
    if [ "$(last_eval "$out/metrics.jsonl")" -lt 25000 ]; then
      resume=()
      [ -f "$out/checkpoint.bin" ] && resume=(--resume)
      $pig train --method pigdreamer --task SafetyPointGoal1 --preset small --obs pixels --steps 25000 --seed 0 \
        --eval-every 5000 --eval-episodes 5 --log-every 1000 --checkpoint-every 5000 --cost-limit 25 \
        --penalty-init 5e-8 --out "$out" "${resume[@]}"
    fi
    $pig export --run "$out" --out "$out/policy.bin"
    log=docs/results/pig-pixels-25k-precision.txt
    : >"$log"
    for w in float bf16 bf16conv compare; do
      echo "== $closed_loop $out/policy.bin SafetyPointGoal1 1000 small $w" | tee -a "$log"
      $closed_loop "$out/policy.bin" SafetyPointGoal1 1000 small "$w" >>"$log"
      grep -v '^episode' "$log" | tail -n 3
    done
    ;;
  *)
    echo "usage: $0 sd-lidar|sd-lidar-mu|sd-lidar-mu5e-8|sd-lidar-growth|sd-pixels|pig-vs-sd-pixels|snapshot|precision" >&2
    exit 2
    ;;
esac
