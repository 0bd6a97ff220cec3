# SPDX-License-Identifier: MIT
"""Tests of tools/report.py (pig report): each statistic on small sets worked by hand
and, where scipy has the statistic, against scipy; the stratified bootstrap; the
grouping, normalisation and budget; bad input; and the written report.md end to end.
Definitions: Agarwal et al. 2021 (rliable)."""
import importlib.util
import json
import os
import re
from pathlib import Path

import numpy as np
import pytest
import scipy.stats

_spec = importlib.util.spec_from_file_location("report", Path(__file__).resolve().parents[2] / "tools" / "report.py")
report = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(report)


def pt(strata, fn):
    return report.point(strata, fn)


# ---------------------------------------------------------------------------
# Aggregate statistics

def test_iqm_cuts_a_quarter_at_each_end_of_the_pooled_scores():
    # 8 pooled scores: 2 cut at each end, [2, 3, 4, 5] left (cutting 1 would leave 22/6).
    strata = [[0, 3, 1, 2], [100, 5, 4, 7]]
    assert pt(strata, report.agg_iqm) == pytest.approx(3.5)
    assert pt(strata, report.agg_iqm) == pytest.approx(scipy.stats.trim_mean(np.concatenate(strata), 0.25))
    # 6 scores: floor(6/4) = 1 cut at each end: mean of [1, 2, 3, 4].
    assert pt([[0, 1, 2], [3, 4, 50]], report.agg_iqm) == pytest.approx(2.5)
    # 5 scores: 1 cut at each end: mean of [2, 3, 10] = 5.
    assert pt([[1, 2, 3, 10, 99]], report.agg_iqm) == pytest.approx(5.0)
    # 3 scores: nothing cut, the plain mean.
    assert pt([[1, 2, 9]], report.agg_iqm) == pytest.approx(4.0)


def test_iqm_matches_scipy_trim_mean_on_random_sets():
    rng = np.random.default_rng(7)
    for n_tasks, n_runs in ((1, 4), (3, 3), (5, 3), (2, 7), (4, 10)):
        strata = [rng.normal(size=n_runs) for _ in range(n_tasks)]
        assert pt(strata, report.agg_iqm) == pytest.approx(scipy.stats.trim_mean(np.concatenate(strata), 0.25))


def test_mean_and_median_are_over_per_task_means_not_pooled_runs():
    # Task means 2, 10, 2: mean 14/3, median 2; pooled the runs would give 30/7 and 3.
    strata = [[1, 3], [10, 10], [0, 0, 6]]
    assert pt(strata, report.agg_mean) == pytest.approx(14 / 3)
    assert pt(strata, report.agg_median) == pytest.approx(2.0)
    # An even number of tasks: the median is the midpoint of the middle two task means.
    assert pt([[1], [2], [4], [9]], report.agg_median) == pytest.approx(3.0)


# ---------------------------------------------------------------------------
# Probability of improvement

def test_probability_of_improvement_by_hand_with_ties():
    # Task 1: x = [3, 4], y = [1, 3, 5]. Pairs: 3>1 (1), 3=3 (1/2), 3<5 (0), 4>1, 4>3 (1, 1),
    # 4<5 (0): 3.5 of 6 = 7/12. Task 2: one tie, 1/2. Mean over tasks: 13/24.
    x, y = [[3, 4], [0]], [[1, 3, 5], [0]]
    assert pt(x + y, lambda ss: report.prob_improvement(ss[:2], ss[2:])) == pytest.approx(13 / 24)
    # All ties: 1/2; complete dominance: 1 and 0.
    assert pt([[2, 2], [2, 2, 2]], lambda ss: report.prob_improvement(ss[:1], ss[1:])) == 0.5
    assert pt([[5, 6], [1, 2]], lambda ss: report.prob_improvement(ss[:1], ss[1:])) == 1.0
    assert pt([[1, 2], [5, 6]], lambda ss: report.prob_improvement(ss[:1], ss[1:])) == 0.0


def test_probability_of_improvement_matches_mann_whitney_and_is_antisymmetric():
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = rng.integers(0, 4, size=int(rng.integers(2, 6))).astype(float)  # small integers: many ties
        y = rng.integers(0, 4, size=int(rng.integers(2, 6))).astype(float)
        p_xy = pt([x, y], lambda ss: report.prob_improvement(ss[:1], ss[1:]))
        p_yx = pt([y, x], lambda ss: report.prob_improvement(ss[:1], ss[1:]))
        u = scipy.stats.mannwhitneyu(x, y, alternative="greater").statistic
        assert p_xy == pytest.approx(u / (len(x) * len(y)))
        assert p_xy + p_yx == pytest.approx(1.0)


# ---------------------------------------------------------------------------
# Stratified bootstrap

def test_stratified_bootstrap_keeps_each_stratum_its_size_and_its_runs():
    strata = [[1.0, 2.0], [10.0, 20.0, 30.0], [100.0, 200.0, 300.0, 400.0]]
    seen = []

    def record(ss):
        seen.append([s.copy() for s in ss])
        return np.zeros(ss[0].shape[0])

    report.stratified_bootstrap(strata, record, reps=500, seed=1, chunk=128)
    assert sum(batch[0].shape[0] for batch in seen) == 500  # every resample, in chunks
    for batch in seen:
        for s, orig in zip(batch, strata):
            assert s.shape[1] == len(orig)  # the stratum's size
            assert set(np.unique(s)) <= set(orig)  # only the stratum's own runs
    # With replacement: some resample repeats a run of the 4-run stratum.
    assert any(len(set(row)) < 4 for batch in seen for row in batch[2])


def test_bootstrap_is_deterministic_for_a_seed():
    strata = [[0.1, 0.5, 0.9], [0.2, 0.4]]
    a = report.stratified_bootstrap(strata, report.agg_iqm, 300, seed=5)
    b = report.stratified_bootstrap(strata, report.agg_iqm, 300, seed=5)
    c = report.stratified_bootstrap(strata, report.agg_iqm, 300, seed=6)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    # Chunking does not change the resamples.
    assert np.array_equal(a, report.stratified_bootstrap(strata, report.agg_iqm, 300, seed=5, chunk=7))


def test_percentile_interval_by_hand_on_two_runs():
    # The mean of a resample of [0, 1] is 0, 1/2 or 1 with probability 1/4, 1/2, 1/4: the
    # 2.5th and 97.5th percentiles of many resamples are 0 and 1.
    est, lo, hi = report.interval([[0.0, 1.0]], report.agg_mean, 4000, seed=0)
    assert (est, lo, hi) == (0.5, 0.0, 1.0)
    # One run: no interval rather than a zero-width one.
    assert report.interval([[3.0], [1.0, 2.0]], report.agg_mean, 100, seed=0) == (pytest.approx(2.25), None, None)


@pytest.mark.parametrize("statistic", ["mean", "iqm", "median"])
def test_interval_equals_scipy_percentile_bootstrap_with_independent_samples(statistic):
    # scipy.stats.bootstrap resamples each of several samples on its own (paired=False):
    # with the tasks as its samples it draws the same resamples as the stratified
    # bootstrap from the same generator, so the percentile intervals agree exactly.
    fn = {"mean": report.agg_mean, "iqm": report.agg_iqm, "median": report.agg_median}[statistic]
    strata = [np.array([0.1, 0.7, 0.3]), np.array([0.9, 0.2, 0.4, 0.6]), np.array([0.5, 0.05])]
    _, lo, hi = report.interval(strata, fn, 999, seed=11)
    res = scipy.stats.bootstrap(tuple(strata), lambda *ss, axis: fn([np.moveaxis(s, axis, -1) for s in ss]),
                                n_resamples=999, vectorized=True, paired=False, method="percentile",
                                confidence_level=0.95, random_state=np.random.default_rng(11))
    assert (lo, hi) == pytest.approx((res.confidence_interval.low, res.confidence_interval.high), abs=1e-12)


def test_probability_of_improvement_interval_resamples_both_methods_like_scipy():
    x = [np.array([0.2, 0.8, 0.5]), np.array([0.1, 0.3])]
    y = [np.array([0.4, 0.6]), np.array([0.2, 0.2, 0.9])]
    poi = lambda ss: report.prob_improvement(ss[:2], ss[2:])  # noqa: E731
    _, lo, hi = report.interval(x + y, poi, 999, seed=2)
    res = scipy.stats.bootstrap(tuple(x + y), lambda *ss, axis: poi([np.moveaxis(s, axis, -1) for s in ss]),
                                n_resamples=999, vectorized=True, paired=False, method="percentile",
                                random_state=np.random.default_rng(2))
    assert (lo, hi) == pytest.approx((res.confidence_interval.low, res.confidence_interval.high), abs=1e-12)


# ---------------------------------------------------------------------------
# Run directories

def make_run(root, name, method="pigdreamer", task="SafetyPointGoal1", seed=0, evals=(), cost_limit=25,
             obs="pixels", extra_lines=(), **config):
    """A run directory: config.json as pig train writes it and metrics.jsonl with a train
    line, an episode line and one eval line per (env_steps, return, cost) or dict."""
    d = Path(root) / name
    d.mkdir(parents=True)
    cfg = {"method": method, "preset": "small", "obs": obs, "task": task, "steps": 60000, "seed": seed,
           "cost_limit": cost_limit, **config}
    (d / "config.json").write_text(json.dumps(cfg, indent=2))
    lines = [json.dumps({"step": 1000, "kind": "train", "updates": 0}),
             json.dumps({"step": 1000, "kind": "episode", "return": 1.0, "cost": 3, "length": 250})]
    for e in evals:
        rec = e if isinstance(e, dict) else {"env_steps": e[0], "return_mean": e[1], "return_std": 0,
                                             "cost_mean": e[2], "cost_std": 0, "episodes": 5}
        lines.append(json.dumps({"step": rec.get("env_steps", 0), "kind": "eval", **rec}))
    (d / "metrics.jsonl").write_text("\n".join(list(lines) + list(extra_lines)) + "\n")
    return str(d)


def analyse(dirs, **kw):
    return report.analyse([report.read_run(d) for d in dirs], reps=kw.pop("reps", 200), **kw)


def test_grouping_by_task_and_method_whatever_the_argument_order(tmp_path):
    dirs = [make_run(tmp_path, f"{m}-{t}-s{s}", method=m, task=t, seed=s, evals=[(1000, s + i, 1.0)])
            for i, m in enumerate(("safedreamer", "pigdreamer")) for t in ("TaskB", "TaskA") for s in (1, 0)]
    res = analyse(dirs)
    assert list(res["groups"]) == [("TaskA", "pigdreamer"), ("TaskA", "safedreamer"),
                                   ("TaskB", "pigdreamer"), ("TaskB", "safedreamer")]
    for (task, method), runs in res["groups"].items():
        assert [(r["task"], r["method"], r["seed"]) for r in runs] == [(task, method, 0), (task, method, 1)]
    shuffled = analyse(list(reversed(dirs)))
    assert report.markdown(shuffled, []) == report.markdown(analyse(dirs), [])


def test_labels_tell_observations_apart_and_label_overrides(tmp_path):
    a = make_run(tmp_path, "a", method="safedreamer", obs="lidar", evals=[(1000, 1, 1)])
    b = make_run(tmp_path, "b", method="safedreamer", obs="pixels", evals=[(1000, 2, 1)])
    res = analyse([a, b])
    assert [m for _, m in res["groups"]] == ["safedreamer/lidar", "safedreamer/pixels"]
    runs = [report.read_run(a, "A"), report.read_run(b, "A")]
    assert list(report.analyse(runs, reps=50)["groups"]) == [("SafetyPointGoal1", "A")]


def test_normalisation_min_max_return_and_cost_over_limit(tmp_path):
    dirs = [make_run(tmp_path, "p0", seed=0, evals=[(1000, 2.0, 10.0)], cost_limit=20),
            make_run(tmp_path, "p1", seed=1, evals=[(1000, 6.0, 30.0)], cost_limit=20),
            make_run(tmp_path, "s0", method="safedreamer", evals=[(1000, 4.0, 20.0)], cost_limit=20),
            make_run(tmp_path, "flat", task="Other", evals=[(1000, 3.0, 5.0)], cost_limit=2)]
    res = analyse(dirs)
    sc = {os.path.basename(k): v for k, v in res["scores"].items()}
    assert sc["p0"] == pytest.approx((0.0, 0.5)) and sc["p1"] == pytest.approx((1.0, 1.5))
    assert sc["s0"] == pytest.approx((0.5, 1.0))
    assert sc["flat"] == pytest.approx((0.0, 2.5))  # one run: empty range, return 0; cost 5 / 2
    assert res["ranges"]["SafetyPointGoal1"] == (2.0, 6.0)
    assert any("same return" in n for n in res["notes"])
    # pigdreamer on SafetyPointGoal1: return mean 4, cost mean 20; 1 of 2 within the limit.
    row = next(r for r in res["per_task"] if r["method"] == "pigdreamer" and r["task"] == "SafetyPointGoal1")
    assert row["return"][0] == 4.0 and row["cost"][0] == 20.0 and row["within"] == 1
    # A cost on the limit is within it (the criterion is cost <= limit).
    assert next(r for r in res["per_task"] if r["method"] == "safedreamer")["within"] == 1
    agg = next(a for a in res["aggregates"] if a["method"] == "pigdreamer")
    # Tasks: SafetyPointGoal1 (scores 0, 1) and Other (0): mean of task means (0.5 + 0) / 2.
    assert agg["return"]["mean"][0] == pytest.approx(0.25) and agg["tasks"] == 2 and agg["runs"] == 3


def test_runs_short_of_the_budget_are_flagged_not_mixed(tmp_path):
    full = [make_run(tmp_path, f"full{s}", seed=s, evals=[(5000, 1.0, 9.0), (10000, 2.0 + s, 4.0)]) for s in (0, 1)]
    short = make_run(tmp_path, "short", seed=2, evals=[(5000, 100.0, 100.0)])
    res = analyse(full + [short])
    assert res["budget"] == 10000
    assert [r["name"] for r, _ in res["left"]] == ["short"]
    assert "short of the budget" in res["left"][0][1]
    assert len(res["groups"][("SafetyPointGoal1", "pigdreamer")]) == 2
    assert res["per_task"][0]["return"][0] == pytest.approx(2.5)  # (2 + 3) / 2, not the short run's 100
    # At 5000 env steps all three reach the budget and are scored there.
    res = analyse(full + [short], at=5000)
    assert not res["left"] and res["per_task"][0]["return"][0] == pytest.approx(34.0)
    # A budget between evaluations scores the last one at or before it.
    res = analyse(full, at=7000)
    assert [r["final"][0] for r in res["kept"]] == [5000, 5000]
    # A run whose first evaluation comes after the budget cannot be scored there.
    late = make_run(tmp_path, "late", seed=3, evals=[(10000, 1.0, 1.0)])
    res = analyse(full + [late], at=7000)
    assert [r["name"] for r, _ in res["left"]] == ["late"] and "after the budget" in res["left"][0][1]
    with pytest.raises(report.DataError, match="no run has an evaluation at or past the budget"):
        analyse(full, at=20000)


def test_per_episode_lists_are_used_when_present(tmp_path):
    d = make_run(tmp_path, "eps", evals=[{"env_steps": 1000, "return_mean": 9.0, "cost_mean": 9.0, "episodes": 4,
                                          "returns": [1, 2, 3, 6], "costs": [0, 0, 4, 0]}])
    ev = report.read_run(d)["evals"][0]
    assert ev == (1000.0, 3.0, 1.0, 4)
    bad = make_run(tmp_path, "bad", evals=[{"env_steps": 1000, "return_mean": 1, "cost_mean": 1, "episodes": 5,
                                            "returns": [1, 2], "costs": [1, 2]}])
    with pytest.raises(report.DataError, match=r"metrics.jsonl:3: .*disagree"):
        report.read_run(bad)


def test_different_cost_limits_on_one_task_are_refused(tmp_path):
    dirs = [make_run(tmp_path, "a", evals=[(1000, 1, 1)], cost_limit=25),
            make_run(tmp_path, "b", method="safedreamer", evals=[(1000, 1, 1)], cost_limit=2)]
    with pytest.raises(report.DataError, match="cost_limit 2 differs"):
        analyse(dirs)


def test_notes_name_repeated_seeds_and_differing_configs(tmp_path):
    dirs = [make_run(tmp_path, "a", seed=0, evals=[(1000, 1, 1)], penalty_init=5e-8),
            make_run(tmp_path, "b", seed=0, evals=[(1000, 2, 1)], penalty_init=5e-7)]
    notes = analyse(dirs)["notes"]
    assert any("seed 0 appears more than once" in n for n in notes)
    assert any("differ in penalty_init" in n for n in notes)


# ---------------------------------------------------------------------------
# Bad input and the command line

def run_main(args, capsys):
    try:
        rc = report.main(args)
    except SystemExit as e:  # argparse's usage errors
        rc = e.code
    return rc, capsys.readouterr().err


def test_bad_input_names_the_file_and_line_and_exits_1(tmp_path, capsys):
    out = str(tmp_path / "out")
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "config.json").write_text("{}")
    rc, err = run_main([str(empty), "--out", out], capsys)
    assert rc == 1 and f"{empty}: no metrics.jsonl" in err

    corrupt = make_run(tmp_path, "corrupt", evals=[(1000, 1, 1)], extra_lines=['{"kind": "eval", "env_'])
    rc, err = run_main([corrupt, "--out", out], capsys)
    assert rc == 1 and re.search(r"corrupt/metrics.jsonl:4: not JSON", err), err

    noeval = make_run(tmp_path, "noeval")
    rc, err = run_main([noeval, "--out", out], capsys)
    assert rc == 1 and "noeval/metrics.jsonl: no eval records" in err

    null = make_run(tmp_path, "null", evals=[{"env_steps": 1000, "return_mean": None, "cost_mean": 1}])
    rc, err = run_main([null, "--out", out], capsys)
    assert rc == 1 and "null/metrics.jsonl:3: eval record without a number for \"return_mean\" (null" in err

    nolimit = make_run(tmp_path, "nolimit", evals=[(1000, 1, 1)], cost_limit=None)
    rc, err = run_main([nolimit, "--out", out], capsys)
    assert rc == 1 and "nolimit/config.json: \"cost_limit\" is missing" in err
    assert not os.path.exists(out)  # nothing written for bad data


@pytest.mark.parametrize("args, message", [
    ([], "required: RUN_DIR"),
    (["run"], "required: --out"),
    (["run", "--out", "o", "--reps", "0"], "--reps: needs a positive integer"),
    (["run", "--out", "o", "--at", "10k"], "--at: needs a positive integer, got '10k'"),
    (["run", "--out", "o", "--seed", "-1"], "--seed: needs an integer >= 0"),
    (["run", "run2", "--out", "o", "--label", "x"], "one --label per run directory"),
])
def test_usage_errors_exit_2(args, message, capsys):
    rc, err = run_main(args, capsys)
    assert rc == 2 and message in err, err


def synthetic_study(root):
    """Two tasks, two methods, three seeds each, ten evaluations of 10 episodes (the
    paper's E = 10) with per-episode lists, and one run that stopped early."""
    dirs = []
    for t, task in enumerate(("SafetyCarGoal1", "SafetyPointGoal1")):
        for m, method in enumerate(("safedreamer", "pigdreamer")):
            for s in range(3):
                evals = []
                for k in range(1, 11):
                    rets = [m * 2 + t + s * 0.5 + k * 0.1 + e * 0.01 for e in range(10)]
                    costs = [max(0.0, 30 - 10 * m - k - s + e) for e in range(10)]
                    evals.append({"env_steps": 1000 * k, "return_mean": float(np.mean(rets)), "return_std": 0,
                                  "cost_mean": float(np.mean(costs)), "cost_std": 0, "episodes": 10,
                                  "returns": rets, "costs": costs})
                dirs.append(make_run(root, f"{method}-{task}-s{s}", method=method, task=task, seed=s, evals=evals))
    dirs.append(make_run(root, "pigdreamer-lost", method="pigdreamer", task="SafetyPointGoal1", seed=3,
                         evals=[(1000, 50.0, 0.0), (2000, 50.0, 0.0)]))
    return dirs


def table_rows(text, heading):
    """The rows of the first Markdown table after `heading`, as lists of cells."""
    block = []
    for ln in text.split(heading, 1)[1].splitlines()[1:]:
        if ln.startswith("|"):
            block.append(ln)
        elif block:
            break
    return [[c.strip() for c in ln.strip("|").split("|")] for ln in block[2:]]


def test_end_to_end_report_md_reads_back(tmp_path, capsys):
    dirs = synthetic_study(tmp_path / "runs")
    out = tmp_path / "out"
    rc, err = run_main(dirs + ["--out", str(out), "--reps", "500", "--seed", "4"], capsys)
    assert rc == 0, err
    text = (out / "report.md").read_text()
    for png in ("final.png", "aggregates.png", "improvement.png", "curves.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f"]({png})" in text

    rows = table_rows(text, "## Final return and cost per task")
    assert [(r[0], r[1], r[2], r[3], r[4]) for r in rows] == [
        ("SafetyCarGoal1", "pigdreamer", "3", "0, 1, 2", "10000"), ("SafetyCarGoal1", "safedreamer", "3", "0, 1, 2", "10000"),
        ("SafetyPointGoal1", "pigdreamer", "3", "0, 1, 2", "10000"),
        ("SafetyPointGoal1", "safedreamer", "3", "0, 1, 2", "10000")]
    # pigdreamer on SafetyPointGoal1 at 10000: episode returns 2 + 1 + 0.5 s + 1 + 0.01 e,
    # mean over e 4.045 + 0.5 s, over seeds 4.545; costs max(0, 30 - 10 - 10 - s + e): mean
    # over e 14.5 - s, over seeds 13.5. All three runs within the limit of 25.
    r = rows[2]
    ret, lo, hi = map(float, re.match(r"(\S+) \[(\S+), (\S+)\]$", r[5]).groups())
    assert ret == pytest.approx(4.545, abs=0.006) and r[6].startswith("13.5 [") and r[7] == "25" and r[8] == "3/3"
    # Each seed's score alone has probability 1/27 > 2.5%: the interval spans them all.
    assert (lo, hi) == pytest.approx((4.045, 5.045), abs=0.006)

    # Normalised: on each task pigdreamer's runs are the best ones (scores 1 at seed 2) and
    # safedreamer's the worst (0 at seed 0); pigdreamer's IQM is higher, and P(pig > sd) = 1.
    agg = table_rows(text, "Median and mean: over tasks")
    assert [(a[0], a[1], a[2], a[3]) for a in agg] == [("return", "pigdreamer", "2", "6"),
                                                      ("return", "safedreamer", "2", "6"),
                                                      ("cost", "pigdreamer", "2", "6"),
                                                      ("cost", "safedreamer", "2", "6")]
    iqm = [float(a[5].split()[0]) for a in agg]
    assert iqm[0] > iqm[1] and iqm[2] < iqm[3]
    poi = table_rows(text, "## Probability of improvement")
    assert poi[0][:3] == ["pigdreamer", "safedreamer", "2"]
    assert poi[0][3].startswith("1 [1, 1]") and poi[0][4].startswith("1 [1, 1]")

    left = table_rows(text, "## Runs left out")
    assert left == [["pigdreamer-lost", "SafetyPointGoal1", "pigdreamer", "3",
                     "last evaluation at 2000 env steps, short of the budget"]]
    assert "Episodes per evaluation: 10" in text

    # The same inputs and seed give the same report; another seed moves an interval.
    out2 = tmp_path / "out2"
    assert run_main(dirs + ["--out", str(out2), "--reps", "500", "--seed", "4"], capsys)[0] == 0
    assert (out2 / "report.md").read_text() == text
    out3 = tmp_path / "out3"
    assert run_main(dirs + ["--out", str(out3), "--reps", "500", "--seed", "5"], capsys)[0] == 0
    assert (out3 / "report.md").read_text() != text


def test_the_worked_example_of_docs_report_md(tmp_path):
    # docs/report.md: tasks A and B (cost limit 25), methods X and Y, two seeds each.
    runs = {("A", "X"): [(10, 5), (30, 20)], ("A", "Y"): [(0, 40), (20, 10)],
            ("B", "X"): [(5, 0), (7, 30)], ("B", "Y"): [(5, 25), (9, 50)]}
    dirs = [make_run(tmp_path, f"{m}-{t}{s}", method=m, task=t, seed=s, evals=[(1000, r, c)])
            for (t, m), rc in runs.items() for s, (r, c) in enumerate(rc)]
    res = analyse(dirs, reps=1000)
    agg = {a["method"]: a for a in res["aggregates"]}
    # Normalised returns: X [1/3, 1] on A, [0, 1/2] on B; Y [0, 2/3] and [0, 1].
    assert agg["X"]["return"]["iqm"][0] == pytest.approx(5 / 12)
    assert agg["X"]["return"]["mean"][0] == pytest.approx(11 / 24)
    assert agg["X"]["return"]["median"][0] == pytest.approx(11 / 24)
    assert agg["Y"]["return"]["iqm"][0] == pytest.approx(1 / 3)
    assert agg["X"]["cost"]["iqm"][0] == pytest.approx(0.5)  # costs / 25: [0.2, 0.8] and [0, 1.2]
    poi = res["improvement"][0]
    assert (poi["x"], poi["y"]) == ("X", "Y")
    assert poi["return"][0] == pytest.approx(9 / 16) and poi["cost"][0] == pytest.approx(3 / 4)
