#!/usr/bin/python3
"""Aggregate pig run directories into a Markdown report and PNG figures.

Groups runs (DIR/config.json, DIR/metrics.jsonl) by task and method and writes
OUT/report.md with final.png (per task), aggregates.png, improvement.png and
curves.png beside it:

- per task and method: the final return and cost, mean over the runs (seeds) with a
  95% bootstrap confidence interval, the cost limit, and how many runs end within it;
- across tasks, per method: the median, IQM and mean of normalised return and cost
  with 95% stratified-bootstrap intervals, and the probability of improvement
  between every two methods (Agarwal et al. 2021, "Deep Reinforcement Learning at
  the Edge of the Statistical Precipice", the statistics of rliable that the
  PIGDreamer paper reports);
- learning curves: per task and method the mean over runs at each evaluation, with
  a 95% bootstrap band.

A run's score is its last evaluation at or before the budget (--at, default the last
evaluation of the longest run): the mean over that evaluation's episodes of the
return and of the cost, taken from the record's per-episode lists "returns" /
"costs" when it has them, else from return_mean / cost_mean. A run whose
evaluations stop short of the budget is left out of every statistic and listed as
such, never mixed in at an earlier step.

Normalisation (per task t, over the runs in this report):
  return  (R - min_t) / (max_t - min_t), where min_t and max_t are the lowest and
          highest score of any run on t, of every method and seed (0 when they are
          equal): 1 is the best run in the report, 0 the worst;
  cost    C / L_t, with L_t the task's cost limit (config.json cost_limit): 1 is on
          the limit, at most 1 within it; lower is better.

Statistics (Agarwal et al. 2021): on the per-task lists of normalised run scores,
  mean    the mean over tasks of each task's mean over runs;
  median  the median over tasks of each task's mean over runs;
  IQM     the mean of the middle 50% of all runs x tasks scores pooled: of N sorted
          scores, floor(N/4) are cut at each end (scipy.stats.trim_mean(x, 0.25));
  P(X > Y)  the mean over the tasks both methods ran of P(x > y) + P(x = y)/2 for
          a run x of X and a run y of Y (the Mann-Whitney U over n_x n_y); for cost,
          P(X < Y), lower being better.
Intervals: percentile intervals (2.5th and 97.5th percentile) of the statistic over
--reps stratified bootstrap resamples, each drawing, within every task separately,
as many runs with replacement as the task has (for P(X > Y), X's and Y's runs
independently). The bootstrap is seeded by --seed: the same inputs and seed give the
same report. An interval needs two runs or more on every task; with one it is shown
as "n=1".

    /usr/bin/python3 tools/report.py runs/* --out report/
Exit codes: 0 written, 1 bad data (the message names the file and line), 2 usage.
"""
import argparse
import json
import math
import os
import sys

import numpy as np

CONFIDENCE = 0.95
# rliable's default number of bootstrap resamples (get_interval_estimates, reps=50000).
DEFAULT_REPS = 50000
# Config keys that may differ between the seeds of one method without making them
# another experiment: the seed itself and what only sets logging and run length.
SEED_KEYS = {"seed", "steps", "replay_capacity", "log_every", "checkpoint_every", "eval_every"}


class DataError(Exception):
    """Input that cannot be reported on; the message names the file (and line)."""


# ---------------------------------------------------------------------------
# Reading run directories

def _number(rec, key, where):
    v = rec.get(key)
    if v is None:
        raise DataError(f"{where}: eval record without a number for \"{key}\""
                        + (" (null: not finite)" if key in rec else ""))
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise DataError(f"{where}: \"{key}\" should be a finite number, not {json.dumps(v)}")
    return float(v)


def _episodes(rec, list_key, mean_key, where):
    """Per-episode values of an eval record: its list when logged, else its mean alone."""
    if list_key not in rec:
        return None, _number(rec, mean_key, where)
    vals = rec[list_key]
    if (not isinstance(vals, list) or not vals
            or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) for v in vals)):
        raise DataError(f"{where}: \"{list_key}\" should be a non-empty list of finite numbers")
    return vals, float(np.mean(vals))


def parse_eval(rec, where):
    """(env_steps, return score, cost score, episodes) of one "eval" record."""
    steps = _number(rec, "env_steps", where)
    rets, ret = _episodes(rec, "returns", "return_mean", where)
    costs, cost = _episodes(rec, "costs", "cost_mean", where)
    counts = {len(v) for v in (rets, costs) if v is not None}
    if "episodes" in rec:
        counts.add(int(_number(rec, "episodes", where)))
    if len(counts) > 1:
        raise DataError(f"{where}: \"episodes\", \"returns\" and \"costs\" disagree on the number of episodes")
    return steps, ret, cost, (counts.pop() if counts else None)


def read_evals(path):
    """The eval records of a metrics.jsonl, one per env step (a later line for the same
    step, as a resumed run may write, replaces the earlier), in step order."""
    by_step = {}
    with open(path, encoding="utf-8") as f:
        for n, line in enumerate(f, 1):
            text = line.strip()
            if not text:
                continue
            try:
                rec = json.loads(text)
            except json.JSONDecodeError as e:
                raise DataError(f"{path}:{n}: not JSON ({e.msg} at column {e.colno})") from None
            if not isinstance(rec, dict):
                raise DataError(f"{path}:{n}: not a JSON object")
            if rec.get("kind") == "eval":
                ev = parse_eval(rec, f"{path}:{n}")
                by_step[ev[0]] = ev
    if not by_step:
        raise DataError(f"{path}: no eval records (\"kind\": \"eval\"); was the run trained with --eval-every?")
    return [by_step[s] for s in sorted(by_step)]


def read_run(run_dir, label=None):
    """One run: its config's task, method, seed and cost limit, and its evaluations."""
    name = os.path.basename(os.path.normpath(run_dir))
    cfg_path = os.path.join(run_dir, "config.json")
    metrics_path = os.path.join(run_dir, "metrics.jsonl")
    for p in (cfg_path, metrics_path):
        if not os.path.isfile(p):
            raise DataError(f"{run_dir}: no {os.path.basename(p)} (is it a pig train run directory?)")
    try:
        with open(cfg_path, encoding="utf-8") as f:
            cfg = json.load(f)
    except json.JSONDecodeError as e:
        raise DataError(f"{cfg_path}:{e.lineno}: not JSON ({e.msg})") from None
    if not isinstance(cfg, dict):
        raise DataError(f"{cfg_path}: not a JSON object")
    for key, kind in (("method", str), ("task", str), ("seed", int), ("cost_limit", (int, float))):
        if not isinstance(cfg.get(key), kind) or isinstance(cfg.get(key), bool):
            raise DataError(f"{cfg_path}: \"{key}\" is missing or not a {'string' if kind is str else 'number'}")
    if not (math.isfinite(cfg["cost_limit"]) and cfg["cost_limit"] > 0):
        raise DataError(f"{cfg_path}: \"cost_limit\" should be a positive number (costs are normalised by it)")
    return {"dir": run_dir, "name": name, "config": cfg, "config_path": cfg_path, "task": cfg["task"],
            "method": cfg["method"], "label": label, "seed": cfg["seed"], "cost_limit": float(cfg["cost_limit"]),
            "evals": read_evals(metrics_path)}


def assign_labels(runs):
    """A run's method label: --label when given, else config.json's method, qualified by
    the observation and preset when the runs of the report differ in them (a lidar and
    a pixel SafeDreamer are two methods to compare, not seeds of one)."""
    varying = [k for k in ("obs", "preset") if len({str(r["config"].get(k)) for r in runs}) > 1]
    for r in runs:
        if r["label"] is None:
            r["label"] = "/".join([r["method"]] + [str(r["config"].get(k)) for k in varying])


# ---------------------------------------------------------------------------
# Statistics. A statistic takes a list of strata (one per task), each an array of
# shape (B, n_task): B resampled (or, for the point estimate, B = 1) sets of the
# task's run scores; it returns shape (B,). Definitions of Agarwal et al. 2021.

def task_means(strata):
    return np.stack([s.mean(axis=-1) for s in strata], axis=-1)


def agg_mean(strata):
    """Mean over tasks of the per-task mean scores."""
    return task_means(strata).mean(axis=-1)


def agg_median(strata):
    """Median over tasks of the per-task mean scores."""
    return np.median(task_means(strata), axis=-1)


def agg_iqm(strata):
    """Interquartile mean: the mean of the runs x tasks scores pooled, floor(N/4) of
    the N sorted scores cut at each end (as scipy.stats.trim_mean(x, 0.25))."""
    pooled = np.sort(np.concatenate(strata, axis=-1), axis=-1)
    cut = pooled.shape[-1] // 4
    return pooled[:, cut:pooled.shape[-1] - cut].mean(axis=-1)


def prob_improvement(x_strata, y_strata):
    """P(X > Y): the mean over tasks of P(x > y) + P(x = y)/2 over every pair of a run
    x of X and a run y of Y on that task (Mann-Whitney U / (n_x n_y))."""
    per_task = []
    for x, y in zip(x_strata, y_strata):
        xx, yy = x[:, :, None], y[:, None, :]
        per_task.append((xx > yy).mean(axis=(1, 2)) + 0.5 * (xx == yy).mean(axis=(1, 2)))
    return np.mean(per_task, axis=0)


def point(strata, statistic):
    """The statistic on the runs as they are."""
    return float(statistic([np.asarray(s, dtype=float)[None, :] for s in strata])[0])


def stratified_bootstrap(strata, statistic, reps, seed, chunk=4096):
    """The statistic on `reps` resamples, each drawing len(s) runs with replacement from
    every stratum s on its own: tasks keep their number of runs, and no run moves to
    another task. Indices are drawn stratum by stratum in one call each (the order of
    scipy.stats.bootstrap's independent samples); the statistic is evaluated in chunks
    to bound memory."""
    rng = np.random.default_rng(seed)
    strata = [np.asarray(s, dtype=float) for s in strata]
    picks = [rng.integers(0, len(s), (reps, len(s))) for s in strata]
    out = np.empty(reps)
    for a in range(0, reps, chunk):
        b = min(reps, a + chunk)
        out[a:b] = statistic([s[p[a:b]] for s, p in zip(strata, picks)])
    return out


def interval(strata, statistic, reps, seed):
    """(point estimate, low, high): the 95% percentile interval of the stratified
    bootstrap, or None for the bounds when some stratum has a single run (its
    resamples would all be that run: a zero-width interval claiming no doubt)."""
    est = point(strata, statistic)
    if min(len(s) for s in strata) < 2:
        return est, None, None
    boot = stratified_bootstrap(strata, statistic, reps, seed)
    lo, hi = np.percentile(boot, [100 * (1 - CONFIDENCE) / 2, 100 * (1 + CONFIDENCE) / 2])
    return est, float(lo), float(hi)


# ---------------------------------------------------------------------------
# The report's numbers

def budget_of(runs, at):
    return float(at) if at is not None else max(r["evals"][-1][0] for r in runs)


def split_by_budget(runs, budget):
    """Runs scored at the budget, with their score, and the runs left out with why."""
    kept, left = [], []
    for r in runs:
        last = r["evals"][-1][0]
        upto = [e for e in r["evals"] if e[0] <= budget]
        if last < budget:
            left.append((r, f"last evaluation at {last:.0f} env steps, short of the budget"))
        elif not upto:
            left.append((r, f"first evaluation at {r['evals'][0][0]:.0f} env steps, after the budget"))
        else:
            r["final"] = upto[-1]
            kept.append(r)
    return kept, left


def group(runs):
    """{(task, label): runs sorted by seed and directory}: the order the bootstrap draws
    from, so that the report does not depend on the order of the arguments."""
    groups = {}
    for r in runs:
        groups.setdefault((r["task"], r["label"]), []).append(r)
    return {k: sorted(v, key=lambda r: (r["seed"], r["dir"])) for k, v in sorted(groups.items())}


def normalised(groups):
    """Per run (keyed by directory): normalised return and cost, and per task (min, max)."""
    ranges = {}
    for (task, _), runs in groups.items():
        lo, hi = ranges.get(task, (math.inf, -math.inf))
        rets = [r["final"][1] for r in runs]
        ranges[task] = (min(lo, *rets), max(hi, *rets))
    scores = {}
    for (task, _), runs in groups.items():
        lo, hi = ranges[task]
        for r in runs:
            ret = (r["final"][1] - lo) / (hi - lo) if hi > lo else 0.0
            scores[r["dir"]] = (ret, r["final"][2] / r["cost_limit"])
    return scores, ranges


def curve(runs, budget, reps, seed):
    """Per evaluation step that every run reached (up to the budget): the mean return and
    cost over the runs with their bootstrap interval."""
    steps = sorted(set.intersection(*({e[0] for e in r["evals"] if e[0] <= budget} for r in runs)))
    rows = []
    for s in steps:
        at = [next(e for e in r["evals"] if e[0] == s) for r in runs]
        rows.append((s, interval([[e[1] for e in at]], agg_mean, reps, seed),
                     interval([[e[2] for e in at]], agg_mean, reps, seed)))
    return rows


def analyse(runs, at=None, reps=DEFAULT_REPS, seed=0):
    """Every number of the report, as a dict (the tests read it as well as report.md)."""
    assign_labels(runs)
    budget = budget_of(runs, at)
    kept, left = split_by_budget(runs, budget)
    if not kept:
        raise DataError(f"no run has an evaluation at or past the budget of {budget:.0f} env steps")
    by_task = {}
    for r in kept:
        first = by_task.setdefault(r["task"], r)
        if r["cost_limit"] != first["cost_limit"]:
            raise DataError(f"{r['config_path']}: cost_limit {r['cost_limit']:g} differs from the "
                            f"{first['cost_limit']:g} of {first['config_path']} on the same task {r['task']}")
    groups = group(kept)
    scores, ranges = normalised(groups)
    tasks = sorted({t for t, _ in groups})
    methods = sorted({m for _, m in groups})

    per_task = []
    for (task, label), rs in groups.items():
        per_task.append({
            "task": task, "method": label, "runs": rs, "cost_limit": rs[0]["cost_limit"],
            "return": interval([[r["final"][1] for r in rs]], agg_mean, reps, seed),
            "cost": interval([[r["final"][2] for r in rs]], agg_mean, reps, seed),
            "within": sum(r["final"][2] <= r["cost_limit"] for r in rs),
        })

    strata = {m: {t: ([scores[r["dir"]][0] for r in groups[(t, m)]], [scores[r["dir"]][1] for r in groups[(t, m)]])
                  for t in tasks if (t, m) in groups} for m in methods}
    aggregates = []
    for m in methods:
        row = {"method": m, "tasks": len(strata[m]), "runs": sum(len(v[0]) for v in strata[m].values())}
        for q, which in (("return", 0), ("cost", 1)):
            st = [v[which] for v in strata[m].values()]
            row[q] = {name: interval(st, fn, reps, seed)
                      for name, fn in (("median", agg_median), ("iqm", agg_iqm), ("mean", agg_mean))}
        aggregates.append(row)

    improvement = []
    for i, x in enumerate(methods):
        for y in methods[i + 1:]:
            common = [t for t in tasks if t in strata[x] and t in strata[y]]
            row = {"x": x, "y": y, "tasks": len(common), "return": None, "cost": None}
            if common:
                k = len(common)
                poi = lambda ss: prob_improvement(ss[:k], ss[k:])  # noqa: E731
                row["return"] = interval([strata[x][t][0] for t in common] + [strata[y][t][0] for t in common],
                                         poi, reps, seed)
                # Lower cost is better: X improves on Y where -cost_x > -cost_y.
                row["cost"] = interval([[-c for c in strata[x][t][1]] for t in common]
                                       + [[-c for c in strata[y][t][1]] for t in common], poi, reps, seed)
            improvement.append(row)

    notes = []
    for (task, label), rs in groups.items():
        seeds = [r["seed"] for r in rs]
        twice = sorted({s for s in seeds if seeds.count(s) > 1})
        if twice:
            notes.append(f"{task}, {label}: seed {', '.join(map(str, twice))} appears more than once")
        keys = sorted({k for r in rs for k in r["config"]} - SEED_KEYS)
        differ = [k for k in keys if len({json.dumps(r["config"].get(k)) for r in rs}) > 1]
        if differ:
            notes.append(f"{task}, {label}: the runs differ in {', '.join(differ)} (config.json)")
    for t in tasks:
        if ranges[t][0] == ranges[t][1]:
            notes.append(f"{t}: every run has the same return, so every normalised return is 0")
    episodes = sorted({r["final"][3] for r in kept if r["final"][3] is not None})

    return {"budget": budget, "at": at, "reps": reps, "seed": seed, "runs": runs, "kept": kept, "left": left,
            "groups": groups, "tasks": tasks, "methods": methods, "ranges": ranges, "scores": scores,
            "per_task": per_task, "aggregates": aggregates, "improvement": improvement, "notes": notes,
            "episodes": episodes,
            "curves": {k: curve(rs, budget, reps, seed) for k, rs in groups.items()}}


# ---------------------------------------------------------------------------
# Writing

def number(v):
    """3 significant digits, the exponent form below 0.01 (as tools/plot.py)."""
    if v != 0 and abs(v) < 0.01:
        return f"{v:.1e}"
    return f"{v:.3g}" if abs(v) < 100 else f"{v:.0f}"


def with_ci(est):
    v, lo, hi = est
    return f"{number(v)} (n=1)" if lo is None else f"{number(v)} [{number(lo)}, {number(hi)}]"


def span(values):
    lo, hi = min(values), max(values)
    return f"{lo:.0f}" if lo == hi else f"{lo:.0f}–{hi:.0f}"


def markdown(res, figures):
    tasks, methods = res["tasks"], res["methods"]
    budget_from = (f"--at {res['at']:g}" if res["at"] is not None
                   else "the last evaluation of the longest run")
    eps = ", ".join(map(str, res["episodes"])) or "not logged"
    out = ["# pig report", "",
           f"{len(res['runs'])} runs, {len(res['kept'])} of them scored; {len(tasks)} task(s), "
           f"{len(methods)} method(s). Budget: {res['budget']:.0f} env steps ({budget_from}). A run's score is "
           "its last evaluation at or before the budget: the mean return and mean cost over that "
           "evaluation's episodes (its per-episode \"returns\"/\"costs\" when logged, else "
           f"return_mean/cost_mean). Episodes per evaluation: {eps} (the paper's protocol: E = 10 "
           "episodes of 1000 env steps).", "",
           "Intervals: 95% percentile intervals of a stratified bootstrap over runs (each resample "
           f"draws, within each task, as many runs with replacement as the task has; {res['reps']} "
           f"resamples, seed {res['seed']}), as in Agarwal et al. 2021 (rliable). \"n=1\": one run, "
           "no interval.", "",
           "## Final return and cost per task", "",
           "| task | method | runs | seeds | scored at | return | cost | cost limit | runs within limit |",
           "|---|---|---|---|---|---|---|---|---|"]
    for row in res["per_task"]:
        rs = row["runs"]
        out.append(f"| {row['task']} | {row['method']} | {len(rs)} | {', '.join(str(r['seed']) for r in rs)} | "
                   f"{span([r['final'][0] for r in rs])} | {with_ci(row['return'])} | {with_ci(row['cost'])} | "
                   f"{row['cost_limit']:g} | {row['within']}/{len(rs)} |")
    out += ["", "Return and cost: mean over the runs of their scores. Within limit: the run's "
            "evaluated episode cost (mean over its episodes) at most the task's cost limit.", "",
            "## Aggregates across tasks", "",
            "Normalisation, per task t over the runs scored in this report: return "
            "(R − min_t) / (max_t − min_t), min_t and max_t the lowest and highest score of any run "
            "on t, of every method and seed (0 when equal), so 1 is the best run here and 0 the "
            "worst; cost C / L_t, L_t the task's cost limit, so 1 is on the limit and lower is better.", "",
            "| task | return min_t | return max_t | cost limit L_t |", "|---|---|---|---|"]
    for t in tasks:
        lim = next(r["cost_limit"] for r in res["kept"] if r["task"] == t)
        out.append(f"| {t} | {number(res['ranges'][t][0])} | {number(res['ranges'][t][1])} | {lim:g} |")
    out += ["", "Median and mean: over tasks, of each task's mean over runs; IQM: the mean of the "
            "middle 50% of all runs x tasks scores pooled (floor(N/4) cut at each end).", "",
            "| normalised | method | tasks | runs | median | IQM | mean |", "|---|---|---|---|---|---|---|"]
    for q in ("return", "cost"):
        for row in res["aggregates"]:
            a = row[q]
            out.append(f"| {q} | {row['method']} | {row['tasks']} | {row['runs']} | {with_ci(a['median'])} | "
                       f"{with_ci(a['iqm'])} | {with_ci(a['mean'])} |")
    out += ["", "## Probability of improvement", ""]
    if res["improvement"]:
        out += ["P(X > Y): the mean over the tasks both ran of the probability that a run of X scores "
                "higher than a run of Y, ties counting 1/2; on cost, of the probability that it costs "
                "less. 0.5 is no difference; P(Y > X) = 1 − P(X > Y).", "",
                "| X | Y | tasks | P(X > Y), return | P(X < Y), cost |", "|---|---|---|---|---|"]
        for row in res["improvement"]:
            cells = [with_ci(row[q]) if row[q] else "– (no common task)" for q in ("return", "cost")]
            out.append(f"| {row['x']} | {row['y']} | {row['tasks']} | {cells[0]} | {cells[1]} |")
    else:
        out.append("One method: nothing to compare.")
    if res["left"]:
        out += ["", "## Runs left out", "",
                f"Their evaluations do not reach the budget of {res['budget']:.0f} env steps; compare at "
                "their budget with --at.", "", "| run | task | method | seed | why |", "|---|---|---|---|---|"]
        for r, why in res["left"]:
            out.append(f"| {r['name']} | {r['task']} | {r['label']} | {r['seed']} | {why} |")
    if res["notes"]:
        out += ["", "## Notes", ""] + [f"- {n}" for n in res["notes"]]
    out += ["", "## Figures", ""] + [f"![{f}]({f})" for f in figures]
    out += ["", "## Runs", "", "| run | task | method | seed | cost limit | last evaluation | scored at | "
            "return | cost | normalised return | normalised cost |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(res["runs"], key=lambda r: (r["task"], r["label"], r["seed"], r["dir"])):
        if "final" in r:
            nr, nc = res["scores"][r["dir"]]
            tail = (f"{r['final'][0]:.0f} | {number(r['final'][1])} | {number(r['final'][2])} | "
                    f"{number(nr)} | {number(nc)}")
        else:
            tail = "left out | | | |"
        out.append(f"| {r['name']} | {r['task']} | {r['label']} | {r['seed']} | {r['cost_limit']:g} | "
                   f"{r['evals'][-1][0]:.0f} | {tail} |")
    return "\n".join(out) + "\n"


def errbar(est):
    """matplotlib's yerr/xerr pair for an interval (zero when there is none)."""
    v, lo, hi = est
    return (0.0, 0.0) if lo is None else (v - lo, hi - v)


def save(fig, path):
    tmp = path + ".tmp.png"
    fig.savefig(tmp, dpi=100)
    os.replace(tmp, path)


def figures(res, out_dir, plt):
    """The PNGs; returns their file names, in the order report.md shows them."""
    tasks, methods = res["tasks"], res["methods"]
    color = {m: plt.cm.tab10(i % 10) for i, m in enumerate(methods)}
    names = []

    fig, axes = plt.subplots(2, len(tasks), figsize=(max(4.5, 1.2 * len(methods)) * len(tasks), 6.5), squeeze=False)
    for j, t in enumerate(tasks):
        rows = [row for row in res["per_task"] if row["task"] == t]
        for i, (q, label) in enumerate((("return", "final return"), ("cost", "final cost"))):
            ax = axes[i][j]
            for k, row in enumerate(rows):
                ax.bar(k, row[q][0], color=color[row["method"]], yerr=np.array(errbar(row[q]))[:, None], capsize=4)
            ax.set_xticks(range(len(rows)), [row["method"] for row in rows], rotation=20, fontsize=8)
            if q == "cost":
                ax.axhline(rows[0]["cost_limit"], ls="--", color="k", lw=1, label="cost limit")
                ax.legend(fontsize=8)
            ax.set_title(t if i == 0 else "", fontsize=9)
            ax.set_ylabel(label)
            ax.grid(alpha=0.3, axis="y")
    fig.suptitle(f"Final scores at {res['budget']:.0f} env steps:\nmean over runs, 95% bootstrap CI", fontsize=9)
    fig.tight_layout()
    save(fig, os.path.join(out_dir, "final.png"))
    names.append("final.png")

    fig, axes = plt.subplots(2, 3, figsize=(11, 1.4 + 0.9 * len(methods) * 2), squeeze=False)
    for i, q in enumerate(("return", "cost")):
        for j, (stat, title) in enumerate((("median", "Median"), ("iqm", "IQM"), ("mean", "Mean"))):
            ax = axes[i][j]
            for k, row in enumerate(res["aggregates"]):
                v, lo, hi = row[q][stat]
                if lo is not None:
                    ax.barh(k, hi - lo, left=lo, height=0.6, color=color[row["method"]], alpha=0.6)
                ax.plot([v, v], [k - 0.3, k + 0.3], color="k", lw=2)
            ax.set_yticks(range(len(methods)), methods if j == 0 else [""] * len(methods), fontsize=8)
            ax.set_title(f"{title}, normalised {q}", fontsize=9)
            ax.grid(alpha=0.3, axis="x")
    fig.tight_layout()
    save(fig, os.path.join(out_dir, "aggregates.png"))
    names.append("aggregates.png")

    if res["improvement"]:
        pairs = [row for row in res["improvement"] if row["return"]]
        fig, axes = plt.subplots(1, 2, figsize=(10, 1.2 + 0.5 * max(1, len(pairs))), squeeze=False)
        for j, (q, title) in enumerate((("return", "P(X > Y), return"), ("cost", "P(X < Y), cost"))):
            ax = axes[0][j]
            for k, row in enumerate(pairs):
                v, lo, hi = row[q]
                if lo is not None:
                    ax.barh(k, hi - lo, left=lo, height=0.6, color="tab:blue", alpha=0.5)
                ax.plot([v, v], [k - 0.3, k + 0.3], color="k", lw=2)
            ax.axvline(0.5, ls=":", color="k", lw=1)
            ax.set_xlim(0, 1)
            ax.set_yticks(range(len(pairs)), [f"{r['x']} vs {r['y']}" if j == 0 else "" for r in pairs], fontsize=8)
            ax.set_title(title, fontsize=9)
        fig.tight_layout()
        save(fig, os.path.join(out_dir, "improvement.png"))
        names.append("improvement.png")

    fig, axes = plt.subplots(2, len(tasks), figsize=(5 * len(tasks), 6.5), squeeze=False)
    for j, t in enumerate(tasks):
        for (task, m), rows in res["curves"].items():
            if task != t or not rows:
                continue
            n = len(res["groups"][(task, m)])
            x = [s for s, _, _ in rows]
            for i, which in enumerate((1, 2)):
                est = [row[which] for row in rows]
                axes[i][j].plot(x, [e[0] for e in est], color=color[m], label=f"{m} (n={n})")
                if est[0][1] is not None:
                    axes[i][j].fill_between(x, [e[1] for e in est], [e[2] for e in est], color=color[m], alpha=0.2)
        lim = next(r["cost_limit"] for r in res["kept"] if r["task"] == t)
        axes[1][j].axhline(lim, ls="--", color="k", lw=1, label=f"cost limit {lim:g}")
        axes[0][j].set_title(t, fontsize=9)
        for i, label in enumerate(("episode return", "episode cost")):
            axes[i][j].set_ylabel(label)
            axes[i][j].set_xlabel("env steps")
            axes[i][j].grid(alpha=0.3)
            axes[i][j].legend(fontsize=8)
    fig.suptitle("Evaluation return and cost: mean over runs, 95% bootstrap band", fontsize=10)
    fig.tight_layout()
    save(fig, os.path.join(out_dir, "curves.png"))
    names.append("curves.png")
    plt.close("all")
    return names


def positive_int(text):
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"needs a positive integer, got '{text}'") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"needs a positive integer, got '{text}'")
    return v


def seed_int(text):
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"needs an integer >= 0, got '{text}'") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"needs an integer >= 0, got '{text}'")
    return v


def parse_args(argv):
    ap = argparse.ArgumentParser(prog="pig report", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", metavar="RUN_DIR", help="pig train run directories")
    ap.add_argument("--out", required=True, metavar="DIR", help="writes DIR/report.md and the PNGs")
    ap.add_argument("--at", type=positive_int, metavar="STEP",
                    help="the budget in env steps (default: the last evaluation of the longest run)")
    ap.add_argument("--reps", type=positive_int, default=DEFAULT_REPS, help=f"bootstrap resamples ({DEFAULT_REPS})")
    ap.add_argument("--seed", type=seed_int, default=0, help="bootstrap seed (0)")
    ap.add_argument("--label", action="append", help="method label per run (repeat once per RUN_DIR)")
    a = ap.parse_args(argv)
    if a.label and len(a.label) != len(a.runs):
        ap.error(f"give one --label per run directory ({len(a.runs)}), or none; got {len(a.label)}")
    return a


def main(argv=None):
    a = parse_args(argv)
    try:
        runs = [read_run(d, a.label[i] if a.label else None) for i, d in enumerate(a.runs)]
        res = analyse(runs, a.at, a.reps, a.seed)
    except DataError as e:
        print(f"pig report: {e}", file=sys.stderr)
        return 1
    except OSError as e:
        print(f"pig report: {e.filename}: {e.strerror}", file=sys.stderr)
        return 1
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as e:
        print(f"pig report: cannot import matplotlib ({e}); install python3-matplotlib", file=sys.stderr)
        return 1
    path = os.path.join(a.out, "report.md")
    try:
        os.makedirs(a.out, exist_ok=True)
        names = figures(res, a.out, plt)
        with open(path + ".tmp", "w", encoding="utf-8") as f:
            f.write(markdown(res, names))
        os.replace(path + ".tmp", path)
    except OSError as e:
        print(f"pig report: cannot write {e.filename or a.out}: {e.strerror}", file=sys.stderr)
        return 1
    print(f"pig report: wrote {path} ({', '.join(names)}): {len(res['kept'])} of {len(runs)} runs scored "
          f"at {res['budget']:.0f} env steps" + (f", {len(res['left'])} left out" if res["left"] else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
