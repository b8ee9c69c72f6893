"""Learning curves (agents.benchmark.curves, made by agents.benchmark): budgets, checkpoints, points, IQM."""

from __future__ import annotations

import json

import pytest

from agents.benchmark.curves import aggregate_curves, checkpoints, log_budgets


def test_log_budgets_are_one_and_three_per_decade_and_end_at_the_total():
    assert log_budgets(1_000_000) == (10_000, 30_000, 100_000, 300_000, 1_000_000)
    assert log_budgets(200_000) == (10_000, 30_000, 100_000, 200_000)
    assert log_budgets(5_000) == (5_000,)
    with pytest.raises(ValueError, match="total"):
        log_budgets(0)


def test_a_benchmark_job_makes_a_learning_curve_on_the_held_out_seeds(tmp_path):
    """A learned job checkpoints at the log budgets below its budget; each point is scored."""
    from agents.benchmark import driver as benchmark
    from agents.benchmark import jobs
    from gear_env import suite

    split = suite.get("gear_env/Fixed-test-small-v1")
    task = jobs.Task("Fixed-small", "gear_env/Fixed-train-small-v1", {}, split.id, {},
                     eval_seed=split.eval_seed, episodes=1, normalize=jobs.suite_score(split.id),
                     controllers=("no-control",))
    res = benchmark.run_benchmark(tmp_path / "out", tasks=[task], agents=["ppo"], seeds=2,
                                  budgets={"ppo": 20_480}, runs=tmp_path / "runs", workers=1, reps=100)
    # 256 envs: the 10,000 mark is first reached at 10,240 (40 vector steps); the final model at 20,480.
    assert [s for s, _ in checkpoints(tmp_path / "runs" / "Fixed-small" / "ppo" / "seed0")] == [10_240]
    runs = res["curves"]["runs"]
    assert len(runs) == 2
    for r in runs:
        assert [p["steps"] for p in r["points"]] == [10_240, 20_480]
        for p in r["points"]:
            assert p["regular_fraction"] in (0.0, 1.0) and -1.0 <= p["score"] <= 2.0
    final = {j["run"]: j["metrics"]["regular_fraction"] for j in res["jobs"] if j["agent"] == "ppo"}
    assert {r["seed"]: r["points"][-1]["regular_fraction"] for r in runs} == final
    c = res["curves"]["aggregate"]["ppo"]
    assert c["budgets"] == [10_240, 20_480] and c["runs"] == [2, 2]
    for iqm, (lo, hi) in zip(c["iqm"], c["iqm_ci"], strict=True):
        assert lo <= iqm <= hi
    assert (tmp_path / "out" / "curves.png").stat().st_size > 0
    assert "## Learning curves" in (tmp_path / "out" / "RESULTS.md").read_text()


def test_aggregate_curves_iqm_of_known_scores():
    recs = [{"task": "T", "algo": "ppo", "budgets": [10], "points": [{"steps": 12, "score": s}]}
            for s in (0.0, 1.0, 1.0, 2.0)]
    c = aggregate_curves(recs, reps=50)["ppo"]
    assert c["budgets"] == [12] and c["iqm"] == [pytest.approx(1.0)]  # middle 50 %: 1, 1


def test_no_curves_evaluates_only_the_final_model_and_keeps_the_default_specs(tmp_path):
    """``--no-curves``: no checkpoints, a one-point curve; specs with curves hash as before."""
    from agents.benchmark import driver as benchmark
    from agents.benchmark import jobs
    from gear_env import suite

    split = suite.get("gear_env/Fixed-test-small-v1")
    task = jobs.Task("Fixed-small", "gear_env/Fixed-train-small-v1", {}, split.id, {},
                     eval_seed=split.eval_seed, episodes=1, normalize=jobs.suite_score(split.id),
                     controllers=("no-control",))
    specs = jobs.job_specs([task], ["ppo"], 1, {"ppo": 20_480}, tmp_path / "runs")
    assert all("curves" not in s for s in specs)  # the hashes --resume matches are unchanged
    lean = jobs.job_specs([task], ["ppo"], 1, {"ppo": 20_480}, tmp_path / "runs", curves=False)
    assert [s.get("curves") for s in lean] == [False, None]  # the learned job only
    assert benchmark.main(["--out", str(tmp_path / "out"), "--runs", str(tmp_path / "runs"),
                           "--tasks", "Fixed-test-small", "--agents", "ppo", "--seeds", "1",
                           "--budget", "ppo=8192", "--episodes", "1", "--no-curves",
                           "--workers", "1", "--reps", "100", "--no-progress"]) == 0
    assert checkpoints(tmp_path / "runs" / "Fixed-test-small-v1" / "ppo" / "seed0") == []
    res = json.loads((tmp_path / "out" / "results.json").read_text())
    # one point, the final model after two 4,096-step rollouts
    assert [[p["steps"] for p in r["points"]] for r in res["curves"]["runs"]] == [[8_192]]
