"""agents.benchmark orchestration on a tiny budget: tables, targets, figures, JSON."""

from __future__ import annotations

import json

import pytest

from agents.benchmark import cases, run_benchmark, target_check


def test_cases_cover_the_issue_grid():
    labels = [c[0] for c in cases()]
    assert len(labels) == 10 and labels[-1].startswith("run-up")
    kws = [c[1] for c in cases()[:-1]]
    assert {k["omega0"] for k in kws} == {0.64, 1.2, "chaotic"}
    assert {k["variance"] for k in kws} == {0.0, 0.000522, 0.00522}


def test_classical_benchmark_writes_the_results_page(tmp_path):
    out = tmp_path / "results"
    res = run_benchmark(out, runs=tmp_path / "runs", algos=[], modes=["frequency"],
                        episodes=2, case_filter="ω0=1.2, var=0.00522",
                        df_gains=(0.5,), df_delays=(1,), tune_episodes=1)
    table = res["modes"]["frequency"]
    assert [r["agent"] for r in table] == ["no-control", "random", "static-detuning",
                                          "delayed-feedback"]
    # Oracle: each row is agents.evaluate of that agent on the held-out seeds; redo two.
    from agents._common import make_env
    from agents.controllers import EnvInfo, make_controller
    from agents.evaluate import evaluate

    env = make_env("gear_env/HelicalGear-v0", {"omega0": 1.2, "variance": 0.00522,
                                               "control": "frequency"})
    info = EnvInfo.from_env(env)
    rows = {r["agent"]: r for r in table}
    for name in ("no-control", "static-detuning"):
        ref = evaluate(make_controller(name, info), env=env, episodes=2, seed=res["seed"])
        assert rows[name]["mean_return"] == ref.mean_return, name
        assert rows[name]["regular_fraction"] == ref.regular_fraction, name
        assert rows[name]["mean_lyapunov"] == ref.mean_lyapunov, name
    assert rows["no-control"]["mean_effort"] == 0.0
    md = (out / "RESULTS.md").read_text()
    assert "| ω0=1.2, var=0.00522 | no-control |" in md and "Quick check" not in md
    assert "no-control regular_fraction" in md
    assert (out / "poincare_frequency_static-detuning.png").is_file()
    assert json.loads((out / "results.json").read_text())["episodes"] == 2


@pytest.mark.slow
def test_tiny_benchmark_with_ppo_trains_once_and_reuses(tmp_path):
    out = tmp_path / "results"
    res = run_benchmark(out, runs=tmp_path / "runs", algos=["ppo"], modes=["frequency"],
                        episodes=2, case_filter="ω0=1.2, var=0.00522", budget_scale=1e-3,
                        df_gains=(0.5,), df_delays=(1,), tune_episodes=1)
    table = res["modes"]["frequency"]
    assert [r["agent"] for r in table] == ["no-control", "random", "static-detuning",
                                          "delayed-feedback", "ppo"]
    for r in table:
        assert 0.0 <= r["regular_fraction"] <= 1.0 and r["mean_return"] <= 0.0
    assert res["training"]["frequency"]["ppo"]["steps"] >= 256
    names = [c[0] for c in target_check(res)]
    assert names[:3] == ["PPO regular_fraction", "no-control regular_fraction",
                         "PPO mean_effort vs static-detuning"]
    md = (out / "RESULTS.md").read_text()
    assert "Quick check" in md and "| ω0=1.2, var=0.00522 | no-control |" in md
    assert (out / "poincare_frequency_ppo.png").is_file()
    assert json.loads((out / "results.json").read_text())["episodes"] == 2
    # A second run reuses the trained model instead of training again.
    again = run_benchmark(out, runs=tmp_path / "runs", algos=["ppo"], modes=["frequency"],
                          episodes=1, case_filter="ω0=1.2, var=0.00522", budget_scale=1e-3,
                          df_gains=(0.5,), df_delays=(1,), tune_episodes=1)
    assert again["training"]["frequency"]["ppo"]["reused"] is True
