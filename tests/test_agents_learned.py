"""What each learned agent read in training (issue 27, item 1): the records and the results page."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from agents.envs import ALGOS
from agents.learning.learned import LEARNED, kind_of, learned_record
from agents.learning.zoo import HYPERPARAMS_DIR, load_hyperparams

ROOT = Path(__file__).resolve().parents[1]
V1_TRAIN = ("gear_env/Fixed-train-small-v1", "gear_env/Windows-train-small-v1",
            "gear_env/Sensing-train-small-v1", "gear_env/Damping-train-small-v1")
# What each shipped yml trains on, checked by hand against the yml files.
EXPECTED = {
    "ppo": ["twin-reward"], "sac": ["twin-reward"], "td3": ["twin-reward"],
    "a2c": ["twin-reward"], "ppo_lstm": ["twin-reward"],
    "bc-ogy": "observation", "dagger-ogy": "observation", "rlpd-ogy": "observation",
    "dagger-lqr": ["lqr-teacher"],
    "ogy-delay+ppo": "observation", "ppo-asym": ["state-critic"], "ppo-orbit": ["orbit-resets"],
    "ppo-obs": "observation", "sac-obs": "observation", "td3-obs": "observation",
    "sac-obs-economy": "observation",
    "ppo-band": "observation", "ppo-band-lyap": ["twin-reward"],
}
HYBRID = {"ogy-delay+ppo": "ogy-delay"}
TEACHERS = {"bc-ogy": "ogy-delay", "dagger-ogy": "ogy-delay", "rlpd-ogy": "ogy-delay",
            "dagger-lqr": "lqr"}


def test_every_learned_agent_has_a_yml_and_a_name_the_cli_takes():
    assert set(LEARNED) == set(ALGOS) == set(EXPECTED)
    for name, agent in LEARNED.items():
        assert (HYPERPARAMS_DIR / agent.yml).is_file(), name


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_record_of_each_shipped_yml_is_derived_from_its_reward_and_teacher(name):
    for env_id in V1_TRAIN:
        env_kwargs = load_hyperparams(name, env_id).get("env_kwargs") or {}
        rec = learned_record(name, env_kwargs)
        assert rec == {"training_reads": EXPECTED[name], "teacher": TEACHERS.get(name),
                       "hybrid": HYBRID.get(name, False)}, (name, env_id)
        # derived, not declared: the reward decides for the agents that read it
        if LEARNED[name].uses_reward:
            assert ("twin-reward" in rec["training_reads"]) == (env_kwargs.get("reward") == "lyapunov")


def test_the_rl_methods_modules_state_the_record_the_registry_derives():
    from agents.hybrid import residual
    from agents.learning import asymmetric, authority, curriculum, from_scratch

    modules = {"ogy-delay+ppo": residual, "ppo-asym": asymmetric, "ppo-orbit": curriculum,
               "ppo-obs": from_scratch, "sac-obs": from_scratch, "td3-obs": from_scratch,
               "sac-obs-economy": from_scratch,
               "ppo-band": authority}
    for name, module in modules.items():
        for env_id in V1_TRAIN:
            env_kwargs = load_hyperparams(name, env_id).get("env_kwargs") or {}
            assert module.READS == learned_record(name, env_kwargs), (name, env_id)


def test_the_reward_decides_the_record_of_a_reward_reading_agent():
    assert learned_record("ppo", {"reward": "return"})["training_reads"] == "observation"
    assert learned_record("ppo", {})["training_reads"] == "observation"  # dispersion, the default
    assert learned_record("sac", {"reward": "dispersion"})["training_reads"] == "observation"
    assert learned_record("rlpd-ogy", {"reward": "lyapunov"})["training_reads"] == ["twin-reward"]
    # BC and DAgger never read the env's reward: only their teacher counts
    assert learned_record("dagger-ogy", {"reward": "lyapunov"})["training_reads"] == "observation"
    assert learned_record("dagger-lqr", {"reward": "lyapunov"})["training_reads"] == ["lqr-teacher"]
    with pytest.raises(ValueError, match="`algo` must be one of"):
        learned_record("dqn", {})


def test_kind_of_each_record():
    assert kind_of(learned_record("ppo", {"reward": "lyapunov"})) == "privileged-trained"
    assert kind_of(learned_record("ppo", {"reward": "return"})) == "observation-trained"
    assert kind_of(learned_record("dagger-lqr", {})) == "imitation"
    assert kind_of({"training_reads": "observation", "teacher": None, "hybrid": "ogy-delay"}) == "hybrid"


@pytest.mark.parametrize("page", ["docs/results", "docs/results/v0", "docs/results/recurrent"])
def test_published_results_carry_the_derived_records_and_the_page_names_the_kind(page):
    from agents.benchmark.report import with_learned

    results = json.loads((ROOT / page / "results.json").read_text())
    stored = results.pop("learned")
    assert with_learned(results)["learned"] == stored  # re-derived from the ymls: no drift
    assert set(stored) == set(results["budgets"])
    assert all(r["training_reads"] == ["twin-reward"] for r in stored.values())
    md = (ROOT / page / "RESULTS.md").read_text()
    verdicts = [line for line in md.splitlines() if line.startswith("| ") and "**" in line]
    assert verdicts and all("**privileged-trained: " in line for line in verdicts)
