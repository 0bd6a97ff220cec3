#!/usr/bin/python3
"""Plot episode return and cost against env steps for one or more pig run directories.

Reads DIR/metrics.jsonl (JSON lines written by pig::train::MetricsLog), takes the
lines of the chosen kind (default "eval"), and draws two panels: episode return and
episode cost, with the cost limit as a dashed line. With --multiplier a third panel
shows the Lagrange multiplier of the "train" lines (key "lambda": λ_k of the
augmented Lagrangian, or the PID penalty). Runs that share a label (--label or the
directory's name) are averaged with a min-max band.

    /usr/bin/python3 tools/plot.py runs/a runs/b --out curves.png --cost-limit 2
"""
import argparse
import json
import os
import sys


def read_records(run):
    """Every JSON line of DIR/metrics.jsonl, parsed once per run."""
    path = os.path.join(run, "metrics.jsonl")
    if not os.path.isfile(path):
        sys.exit(f"plot: {run}: no metrics.jsonl (is this a pig run directory?)")
    records = []
    with open(path) as f:
        for n, line in enumerate(f, 1):
            line = line.strip()
            if not line:
                continue
            try:
                records.append(json.loads(line))
            except json.JSONDecodeError as e:
                sys.exit(f"plot: {path}:{n}: not JSON ({e})")
    return path, records


def series(path, records, kind, x_key, key):
    """x and y of the records of `kind` that carry both x_key and key."""
    xs, ys = [], []
    for rec in records:
        if rec.get("kind") != kind or x_key not in rec or rec.get(key) is None:
            continue
        xs.append(rec[x_key])
        ys.append(rec[key])
    if not xs:
        sys.exit(f"plot: {path}: no '{kind}' lines with {x_key} and {key}")
    return xs, ys


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", help="run directories holding metrics.jsonl")
    ap.add_argument("--out", required=True, help="output PNG path")
    ap.add_argument("--kind", default="eval", help="metrics line kind to plot (eval or episode)")
    ap.add_argument("--x", default="env_steps", help="x-axis key")
    ap.add_argument("--return-key", default="return_mean")
    ap.add_argument("--cost-key", default="cost_mean")
    ap.add_argument("--cost-limit", type=float, default=None, help="draw the cost limit")
    ap.add_argument("--label", action="append", help="label per run (default: directory name)")
    ap.add_argument("--title", default=None)
    ap.add_argument("--multiplier", action="store_true", help="add a panel of the train lines' lambda")
    a = ap.parse_args(argv)
    if a.label and len(a.label) != len(a.runs):
        sys.exit("plot: give one --label per run, or none")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    # One panel per (kind, x key, value key); each holds every label's curve.
    panels = [(a.kind, a.x, a.return_key, "episode return"), (a.kind, a.x, a.cost_key, "episode cost")]
    if a.multiplier:
        panels.append(("train", "step", "lambda", "Lagrange multiplier"))
    labels = [a.label[i] if a.label else os.path.basename(os.path.normpath(run)) for i, run in enumerate(a.runs)]
    records = [read_records(run) for run in a.runs]

    fig, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 4))
    for ax, (kind, x_key, key, ylabel) in zip(axes, panels):
        groups = {}
        for label, (path, recs) in zip(labels, records):
            groups.setdefault(label, []).append(series(path, recs, kind, x_key, key))
        for label, runs in groups.items():
            n = min(len(xs) for xs, _ in runs)
            x = runs[0][0][:n]
            cols = [ys[:n] for _, ys in runs]
            mean = [sum(c[j] for c in cols) / len(cols) for j in range(n)]
            line, = ax.plot(x, mean, label=f"{label} (n={len(runs)})" if len(runs) > 1 else label)
            if len(runs) > 1:
                lo = [min(c[j] for c in cols) for j in range(n)]
                hi = [max(c[j] for c in cols) for j in range(n)]
                ax.fill_between(x, lo, hi, alpha=0.2, color=line.get_color())
        ax.set_ylabel(ylabel)
    if a.cost_limit is not None:
        axes[1].axhline(a.cost_limit, ls="--", color="k", lw=1, label=f"cost limit {a.cost_limit:g}")
    for ax in axes:
        ax.set_xlabel("env steps")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    if a.title:
        fig.suptitle(a.title)
    fig.tight_layout()
    tmp = a.out + ".tmp.png"
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, a.out)
    print(f"plot: wrote {a.out}")


if __name__ == "__main__":
    main()
