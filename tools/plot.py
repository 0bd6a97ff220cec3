#!/usr/bin/python3
"""Plot episode return and cost against env steps for one or more pig run directories.

Reads DIR/metrics.jsonl (JSON lines written by pig::train::MetricsLog), takes the
lines of the chosen kind (default "eval"), and draws two panels: episode return and
episode cost, with the cost limit as a dashed line. With --multiplier a third panel
shows the Lagrange multiplier of the "train" lines (key "lambda": λ_k of the
augmented Lagrangian, or the PID penalty). With --constraint a further panel shows,
from the "train" lines, the estimate the Lagrangian bounds by the cost limit ("j_c",
solid) beside the same estimator applied to the last finished training episode's real
costs ("last_episode_j_c", dashed) and that episode's summed cost ("last_episode_cost",
dotted), all against env steps (docs/constraint.md says how they relate). Runs that
share a label (--label or the directory's name) are averaged with a min-max band.

--until N drops every line past N on the x axis, so that runs of different lengths are
compared at one budget. --table T.md also writes the numbers behind the return and cost
panels as a Markdown table: one column per x value that every run of a label reached,
one row per label and quantity, each cell the mean over the label's runs and, for two
runs or more, their sample standard deviation across runs (not the spread of one
evaluation's episodes); with --multiplier, the λ of the last train line at or before
that x as well.

    /usr/bin/python3 tools/plot.py runs/a runs/b --out curves.png --cost-limit 2
"""
import argparse
import json
import math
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


def series(path, records, kind, x_key, key, until=None):
    """x and y of the records of `kind` that carry both x_key and key (x <= until, if given)."""
    xs, ys = [], []
    for rec in records:
        if rec.get("kind") != kind or x_key not in rec or rec.get(key) is None:
            continue
        if until is not None and rec[x_key] > until:
            continue
        xs.append(rec[x_key])
        ys.append(rec[key])
    if not xs:
        past = f" at or before {x_key} {until:g}" if until is not None else ""
        sys.exit(f"plot: {path}: no '{kind}' lines with {x_key} and {key}{past}")
    return xs, ys


def number(v):
    """A table cell's number: 3 significant digits, the exponent form below 0.01."""
    if v != 0 and abs(v) < 0.01:
        return f"{v:.1e}"
    return f"{v:.3g}" if abs(v) < 100 else f"{v:.0f}"


def cell(values):
    """Mean over runs, and the sample standard deviation across them for n >= 2."""
    mean = sum(values) / len(values)
    if len(values) < 2:
        return number(mean)
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (len(values) - 1))
    return f"{number(mean)} ± {number(sd)}"


def at_or_before(xs, ys, x):
    """y of the last point whose x is at or before x, or None."""
    found = None
    for xi, yi in zip(xs, ys):
        if xi <= x:
            found = yi
    return found


def write_table(path, labels, curves, a):
    """The return and cost panels' numbers (and λ with --multiplier) as a Markdown table;
    curves[p][i] is panel p's series of run i, as plotted."""
    groups = {}
    for i, label in enumerate(labels):
        ret, cost = curves[0][i], curves[1][i]
        lam = curves[2][i] if a.multiplier else None
        groups.setdefault(label, []).append((ret, cost, lam))
    # Columns: the x values every run of some label reached, in order.
    columns = set()
    for runs in groups.values():
        columns |= set.intersection(*(set(ret[0]) for ret, _, _ in runs))
    columns = sorted(columns)
    quantities = [("return", 0), ("cost", 1)] + ([("λ", 2)] if a.multiplier else [])
    lines = ["| " + a.x.replace("_", " ") + " | " + " | ".join(f"{x:g}" for x in columns) + " |",
             "|---" * (len(columns) + 1) + "|"]
    for name, q in quantities:
        for label, runs in groups.items():
            row = []
            for x in columns:
                vals = []
                for run in runs:
                    xs, ys = run[q]
                    if q == 2:
                        if x in run[0][0]:
                            vals.append(at_or_before(xs, ys, x))
                    elif x in xs:
                        vals.append(ys[xs.index(x)])
                vals = [v for v in vals if v is not None]
                row.append(cell(vals) if len(vals) == len(runs) else "–")
            n = f" (n={len(runs)})" if len(runs) > 1 else ""
            lines.append(f"| {name}, {label}{n} | " + " | ".join(row) + " |")
    spread = "mean ± sample standard deviation across a label's runs" if any(
        len(r) > 1 for r in groups.values()) else "one run per label"
    lines.append("")
    lines.append(f"Each cell: the '{a.kind}' lines' {a.return_key} / {a.cost_key}"
                 + (", and λ of the last train line at or before that step" if a.multiplier else "")
                 + f"; {spread}; '–' where not every run of the label reached that step.")
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write("\n".join(lines) + "\n")
    os.replace(tmp, path)
    print(f"plot: wrote {path}")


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
    ap.add_argument("--constraint", action="store_true",
                    help="add a panel of the train lines' j_c, last_episode_j_c and last_episode_cost")
    ap.add_argument("--until", type=float, default=None, help="drop every point past this x value")
    ap.add_argument("--table", default=None, help="also write the return/cost numbers as a Markdown table")
    a = ap.parse_args(argv)
    if a.label and len(a.label) != len(a.runs):
        sys.exit("plot: give one --label per run, or none")
    if a.until is not None and not (a.until > 0 and math.isfinite(a.until)):
        sys.exit(f"plot: --until needs a positive number, got {a.until:g}")

    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as e:
        sys.exit(f"plot: cannot import matplotlib ({e}); install python3-matplotlib")

    # One panel per (kind, x key, value key); each holds every label's curve.
    panels = [(a.kind, a.x, a.return_key, "episode return"), (a.kind, a.x, a.cost_key, "episode cost")]
    if a.multiplier:
        panels.append(("train", "step", "lambda", "Lagrange multiplier"))
    labels = [a.label[i] if a.label else os.path.basename(os.path.normpath(run)) for i, run in enumerate(a.runs)]
    records = [read_records(run) for run in a.runs]

    # Each run's series per panel, extracted once for the plot and the table.
    curves = [[series(path, recs, kind, x_key, key, a.until) for path, recs in records]
              for kind, x_key, key, _ in panels]

    # The constraint panel: three series per run, drawn apart from `panels` (whose
    # curves the table reads).
    constraint_keys = [("j_c", "-", "J_c (model estimate)"),
                       ("last_episode_j_c", "--", "J_c of the last episode's real costs"),
                       ("last_episode_cost", ":", "last episode's cost")]
    constraint = ([[series(path, recs, "train", "step", key, a.until) for path, recs in records]
                   for key, _, _ in constraint_keys] if a.constraint else [])

    n_axes = len(panels) + (1 if a.constraint else 0)
    fig, axes = plt.subplots(1, n_axes, figsize=(5.5 * n_axes, 4))
    if a.constraint:
        ax = axes[-1]
        groups = {}
        for i, label in enumerate(labels):
            groups.setdefault(label, []).append(i)
        for label, idx in groups.items():
            color = None
            for (key, style, name), per_run in zip(constraint_keys, constraint):
                runs = [per_run[i] for i in idx]
                n = min(len(xs) for xs, _ in runs)
                mean = [sum(ys[j] for _, ys in runs) / len(runs) for j in range(n)]
                line, = ax.plot(runs[0][0][:n], mean, ls=style, color=color, label=f"{label}: {name}")
                color = line.get_color()
        if a.cost_limit is not None:
            ax.axhline(a.cost_limit, ls="--", color="k", lw=1, label=f"cost limit {a.cost_limit:g}")
        ax.set_ylabel("constraint (train lines)")
    for ax, (_, _, _, ylabel), panel in zip(axes, panels, curves):
        groups = {}
        for label, run in zip(labels, panel):
            groups.setdefault(label, []).append(run)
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
    if a.table:
        write_table(a.table, labels, curves, a)


if __name__ == "__main__":
    main()
