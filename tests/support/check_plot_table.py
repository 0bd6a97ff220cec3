#!/usr/bin/python3
"""Checks a `pig plot --table` file against the run's metrics.jsonl, read here on its own.

    check_plot_table.py TABLE.md RUN_DIR UNTIL N_RUNS [--multiplier]

The table must have one column per eval line of RUN_DIR at or before UNTIL env steps (and
none past it), and in each column the eval line's return_mean and cost_mean (and, with
--multiplier, the lambda of the last train line at or before that step) to the 3
significant digits the table prints. N_RUNS is how often RUN_DIR was given under one
label: for 2 or more the rows carry "(n=N)" and a spread of 0 across the identical runs.
"""
import json
import sys


def close(got, want):
    # The table prints 3 significant digits, 2 in its exponent form (below 0.01).
    tol = (0.05 if abs(want) < 0.01 else 0.005) * abs(want)
    return abs(got - want) <= tol + 1e-12


def main():
    table_path, run, until, n_runs = sys.argv[1], sys.argv[2], float(sys.argv[3]), int(sys.argv[4])
    multiplier = "--multiplier" in sys.argv[5:]
    records = [json.loads(line) for line in open(run + "/metrics.jsonl") if line.strip()]
    evals = [r for r in records if r["kind"] == "eval" and r["env_steps"] <= until]
    trains = [r for r in records if r["kind"] == "train" and "lambda" in r]
    lines = [line for line in open(table_path).read().splitlines() if line.startswith("|")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    print("header", header)
    want_steps = [r["env_steps"] for r in evals]
    if header[0] != "env steps" or [float(c) for c in header[1:]] != [float(s) for s in want_steps]:
        sys.exit(f"columns {header[1:]} are not the eval steps at or before {until:g}: {want_steps}")
    rows = {}
    for line in lines[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[cells[0]] = cells[1:]
    suffix = f" (n={n_runs})" if n_runs > 1 else ""
    expect = {"return": [r["return_mean"] for r in evals], "cost": [r["cost_mean"] for r in evals]}
    if multiplier:
        expect["λ"] = [[t["lambda"] for t in trains if t["step"] <= s][-1] for s in want_steps]
    if len(rows) != len(expect):
        sys.exit(f"rows {list(rows)}, want one per quantity of {list(expect)}")
    for quantity, values in expect.items():
        name = next((k for k in rows if k.startswith(quantity + ", ") and k.endswith(suffix)), None)
        if name is None:
            sys.exit(f"no row for {quantity} ending in '{suffix}' among {list(rows)}")
        for cell, want in zip(rows[name], values):
            parts = cell.split(" ± ")
            if (len(parts) == 2) != (n_runs > 1):
                sys.exit(f"{name}: cell '{cell}' has the wrong form for {n_runs} run(s)")
            if not close(float(parts[0]), want):
                sys.exit(f"{name}: cell '{cell}' is not {want}")
            if len(parts) == 2 and float(parts[1]) != 0.0:
                sys.exit(f"{name}: cell '{cell}': identical runs must spread by 0")
    print("table matches", run)


if __name__ == "__main__":
    main()
