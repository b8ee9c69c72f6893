"""Learning curves (agents.curves): budgets, checkpoints, closed-loop points, aggregation."""

from __future__ import annotations

import json

import pytest

from agents.curves import aggregate_curves, checkpoints, log_budgets, main, run_curves

TINY_PPO = {"n_envs": 8, "n_steps": 16, "batch_size": 64, "n_epochs": 1,
            "policy_kwargs": "dict(net_arch=[8])", "eval_freq": 10**9, "save_freq": 10**9}


def test_log_budgets_are_one_and_three_per_decade_and_end_at_the_total():
    assert log_budgets(1_000_000) == (10_000, 30_000, 100_000, 300_000, 1_000_000)
    assert log_budgets(200_000) == (10_000, 30_000, 100_000, 200_000)
    assert log_budgets(5_000) == (5_000,)
    with pytest.raises(ValueError, match="total"):
        log_budgets(0)


def test_run_curves_checkpoints_evaluates_and_aggregates(tmp_path):
    res = run_curves(["Fixed"], ["ppo"], 2, budget=384, first=128, out=tmp_path / "c",
                     runs_dir=tmp_path / "runs", episodes=1, reps=50, hyperparams=TINY_PPO)
    # Checkpoints at the first rollout step at or past each budget (multiples of 8 envs).
    assert [s for s, _ in checkpoints(tmp_path / "runs" / "Fixed__ppo__0")] == [128, 384]
    assert len(res["runs"]) == 2
    for rec in res["runs"]:
        assert rec["test_env_id"].endswith("Fixed-test-v0")
        assert [p["steps"] for p in rec["points"]] == [128, 384]
        for p in rec["points"]:
            assert p["regular_fraction"] in (0.0, 1.0) and -1.0 <= p["score"] <= 2.0
    c = res["curves"]["ppo"]
    assert c["budgets"] == [128, 384] and c["runs"] == [2, 2]
    for iqm, (lo, hi) in zip(c["iqm"], c["iqm_ci"], strict=True):
        assert lo <= iqm <= hi
    saved = json.loads((tmp_path / "c" / "results.json").read_text())
    assert saved["protocol"]["budgets"] == [128, 384] and len(saved["runs"]) == 2
    assert (tmp_path / "c" / "curves.png").stat().st_size > 0
    # --resume keeps finished runs: same records, nothing retrained.
    before = sorted(p.stat().st_mtime_ns for p in (tmp_path / "runs").rglob("model_*_steps.zip"))
    again = run_curves(["Fixed"], ["ppo"], 2, budget=384, first=128, out=tmp_path / "c",
                       runs_dir=tmp_path / "runs", episodes=1, reps=50, hyperparams=TINY_PPO, resume=True)
    after = sorted(p.stat().st_mtime_ns for p in (tmp_path / "runs").rglob("model_*_steps.zip"))
    assert before == after and again["runs"] == res["runs"]


def test_aggregate_curves_iqm_of_known_scores():
    recs = [{"task": "T", "algo": "ppo", "budgets": [10], "points": [{"steps": 12, "score": s}]}
            for s in (0.0, 1.0, 1.0, 2.0)]
    c = aggregate_curves(recs, reps=50)["ppo"]
    assert c["budgets"] == [12] and c["iqm"] == [pytest.approx(1.0)]  # middle 50 %: 1, 1


@pytest.mark.parametrize("args, needle", [(["--tasks", "Nope"], "task"), (["--algos", "dqn"], "--algos"),
                                          (["--seeds", "0"], "--seeds")])
def test_cli_bad_input_is_one_line_and_exit_2(args, needle, tmp_path, capsys):
    assert main(["--out", str(tmp_path), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]
