#!/usr/bin/python3
"""Every registered task trains a few updates with `pig train` (a CLI smoke test).

    cli_every_task.py PIG OUTDIR

The task names come from the binary itself: a mistyped --task must exit 2 and list
the registered names. Each name then trains a handful of Tiny updates, alternately
SafeDreamer on lidar and PIGDreamer on pixels (the Tiny models the test build
compiles), and its config.json must record the task's own vector sizes within the
record's, as the run's first stderr line reports them.
"""
import json
import os
import re
import shutil
import subprocess
import sys


def fail(msg):
    print(f"cli_every_task: {msg}")
    sys.exit(1)


def main():
    pig, out = sys.argv[1], sys.argv[2]
    shutil.rmtree(out, ignore_errors=True)
    os.makedirs(out)
    bad = subprocess.run([pig, "train", "--task", "SafetyPointGoal9", "--out", os.path.join(out, "typo")],
                         capture_output=True, text=True)
    m = re.search(r"unknown task 'SafetyPointGoal9'; known tasks: ([^\n]*)", bad.stderr)
    if bad.returncode != 2 or not m:
        fail(f"a mistyped task should exit 2 listing the known tasks, got {bad.returncode}:\n{bad.stderr}")
    names = [n.strip() for n in m.group(1).split(",")]
    if len(set(names)) != len(names) or not all(re.fullmatch(r"Safety[A-Za-z0-9]+", n) for n in names):
        fail(f"the known-task list does not parse: {names}")
    for i, task in enumerate(names):
        method, obs = ("safedreamer", "lidar") if i % 2 == 0 else ("pigdreamer", "pixels")
        d = os.path.join(out, task)
        # 60 env steps = 15 policy steps: the prefill of B*T = 10 records, then ~5 updates.
        cmd = [pig, "train", "--method", method, "--preset", "tiny", "--obs", obs, "--task", task, "--steps", "60",
               "--train-ratio", "10", "--eval-every", "0", "--log-every", "60", "--checkpoint-every", "0",
               "--seed", str(i), "--quiet", "--out", d]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0 or "finished at 60/60" not in r.stdout:
            fail(f"{' '.join(cmd)} exited {r.returncode}:\n{r.stdout}{r.stderr}")
        with open(os.path.join(d, "config.json")) as f:
            cfg = json.load(f)
        ts, tp = cfg["task_sensor_size"], cfg["task_privileged_size"]
        rs, rp = cfg["record_sensor_size"], cfg["record_privileged_size"]
        # Lidar records hold the sensor vector padded to rs; pixel records hold none (rs = 0).
        fits = 0 < ts <= rs if obs == "lidar" else rs == 0
        if cfg["task"] != task or not (0 < tp <= rp) or not fits:
            fail(f"{task}: config.json sizes {ts}/{tp} in a record of {rs}/{rp} ({obs})")
        want = (f"record: {ts} of {rs} sensor values, {tp} of {rp} privileged values" if obs == "lidar"
                else f"record: image, {tp} of {rp} privileged values")
        if want not in r.stderr:
            fail(f"{task}: stderr does not report '{want}':\n{r.stderr}")
        with open(os.path.join(d, "metrics.jsonl")) as f:
            train = [json.loads(l) for l in f if '"kind": "train"' in l]
        if not train or train[-1].get("updates", 0) < 3 or "wm_loss" not in train[-1]:
            fail(f"{task}: expected a train line after a few updates, got {train}")
        print(f"{task}: {method} {obs}, sensors {ts}/{rs}, privileged {tp}/{rp}, "
              f"{int(train[-1]['updates'])} updates")
    print(f"cli_every_task: {len(names)} tasks trained")


if __name__ == "__main__":
    main()
