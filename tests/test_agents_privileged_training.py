"""Privileged training, observation-only deployment: ppo-asym (a critic that reads the true
state, agents.learning.asymmetric) and ppo-orbit (starts near the orbit,
agents.learning.curriculum). Tiny budgets on a cheap env (32-64 RK4 steps per period)."""

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch  # noqa: E402

from agents.envs import RL_METHODS, make_env  # noqa: E402
from agents.evaluate import SB3Agent  # noqa: E402
from agents.evaluation.judge import run_episode  # noqa: E402
from agents.learning import asymmetric, curriculum  # noqa: E402
from agents.learning.training import load_hyperparams, make_vec_env, train  # noqa: E402
from gear_env._compat import NATIVE_VECTOR  # noqa: E402

# The true state and the curriculum's set_state come from the native vector env (Gymnasium
# 1.x); on 0.29 the curriculum refuses SB3's DummyVecEnv in one sentence.
needs_native = pytest.mark.skipif(not NATIVE_VECTOR, reason="the native vector env needs "
                                  "Gymnasium's 1.x vector API, missing on 0.29")

ENV = "gear_env/HelicalGear-v0"
CHEAP = {"omega0": 1.2, "max_detuning": 0.01, "variance": 5.22e-5, "steps_per_period": 32,
         "warmup_periods": 20, "reward": "return"}
TINY = {"n_steps": 16, "batch_size": 64, "policy_kwargs": "dict(net_arch=[8])"}


def _train(tmp_path, algo, env_kwargs=CHEAP, **hyper):
    return train(algo, env_id=ENV, env_kwargs=env_kwargs, out=tmp_path / algo, timesteps=256,
                 n_envs=8, seed=0, hyperparams={**TINY, **hyper}, progress_bar=False,
                 tensorboard=False, eval_freq=10**9, save_freq=10**9)


def test_records_and_ymls():
    assert asymmetric.READS == {"training_reads": ["state-critic"], "teacher": None,
                                "hybrid": False}
    assert curriculum.READS == {"training_reads": ["orbit-resets"], "teacher": None,
                                "hybrid": False}
    for name, wrapper in (("ppo-asym", "agents.learning.asymmetric.StateObservationVecEnv"),
                          ("ppo-orbit", "agents.learning.curriculum.OrbitStartVecEnv")):
        assert RL_METHODS[name] == "ppo"
        for split in ("Fixed", "Windows", "Sensing", "Damping"):
            entry = load_hyperparams(name, f"gear_env/{split}-train-small-v1")
            assert entry["vec_env_wrapper"] == wrapper
            assert entry["env_kwargs"]["reward"] == "return"  # the privilege is only the named one


def test_asymmetric_critic_reads_the_state_and_the_actor_does_not(tmp_path):
    res = _train(tmp_path, "ppo-asym")
    agent = SB3Agent(res.out)
    policy = agent.model.policy
    assert isinstance(policy, asymmetric.AsymmetricActorCriticPolicy)
    assert isinstance(agent.deployment, asymmetric.ObservationOnlyDeployment)
    assert policy.pi_features_extractor.keys == ("obs",)
    assert policy.vf_features_extractor.keys == ("obs", "state")
    env = make_env(ENV, CHEAP)
    obs, info = env.reset(seed=1_000_000)
    rng = np.random.default_rng(0)
    o = torch.as_tensor(obs[None, :])
    s1 = torch.as_tensor(info["state"][None, :], dtype=torch.float32)
    s2 = torch.as_tensor(rng.normal(size=(1, 14)), dtype=torch.float32)
    with torch.no_grad():
        v1 = policy.predict_values({"obs": o, "state": s1})
        v2 = policy.predict_values({"obs": o, "state": s2})
        a1 = policy.get_distribution({"obs": o, "state": s1}).distribution.mean
        a2 = policy.get_distribution({"obs": o, "state": s2}).distribution.mean
    assert not torch.equal(v1, v2)  # the critic reads the state
    assert torch.equal(a1, a2)  # the actor does not
    # deployed on the observation alone: the same action as with the true state beside it
    a_dep, _ = agent.predict(obs)
    x = agent.normalize({"obs": obs[None, :], "state": info["state"][None, :].astype(np.float32)})
    a_state, _ = agent.model.predict(x, deterministic=True)
    assert np.array_equal(a_dep, a_state[0])
    ep = run_episode(agent, env, seed=1_000_000)
    assert ep.length == 256


@needs_native
def test_asymmetric_training_sees_the_true_state():
    venv = asymmetric.StateObservationVecEnv(make_vec_env(ENV, CHEAP, 4, 0, info_keys=()))
    obs = venv.reset()
    assert np.allclose(obs["state"], venv.venv.venv.state, atol=1e-6)
    venv.step_async(np.zeros((4, 1), dtype=np.float32))
    obs, _, _, _ = venv.step_wait()
    assert obs["obs"].shape == (4, 19)
    assert np.allclose(obs["state"], venv.venv.venv.state, atol=1e-6)
    with pytest.raises(ValueError, match="`actor_keys` must not include 'state'"):
        asymmetric.AsymmetricActorCriticPolicy(venv.observation_space, venv.action_space,
                                               lambda _: 1e-3, actor_keys=("obs", "state"))


@needs_native
def test_curriculum_starts_near_the_orbit_and_moves_out():
    env_kwargs = {**CHEAP, "steps_per_period": 64}
    venv = curriculum.OrbitStartVecEnv(make_vec_env(ENV, env_kwargs, 8, 0, info_keys=()),
                                       radii=(0.01, 0.1), window=4, env_resets=0.0, seed=0)
    orbit = venv.orbit.points
    assert venv.orbit.period == 4 and venv.orbit.residual < 1e-6
    obs = venv.reset()
    x = venv.native.state

    def dist(states):
        return np.min(np.linalg.norm(states[:, None, :] - orbit[None], axis=2), axis=1)

    assert np.all(dist(x) <= 0.01 + 1e-12) and np.any(dist(x) > 0.0)
    # the observation shows the start: its newest point is the start's (x13, x14), scaled
    assert np.allclose(obs[:, 14] * 0.5 + 0.75, x[:, 12], atol=1e-5)
    assert venv.radius == 0.01
    for _ in range(4):
        venv.record(True)  # four successes at the first rung: one rung out
    assert venv.radius == 0.1
    venv.reset()
    d = dist(venv.native.state)
    assert np.all(d <= 0.1 + 1e-12) and d.max() > 0.01  # farther out, still within r
    assert [lvl for lvl, _ in venv.starts] == [0] * 8 + [1] * 8
    for _ in range(4):
        venv.record(False)  # failures never move it out (nor past the last rung)
    assert venv.radius == 0.1
    # success is the last state within success_radius of the orbit
    assert venv.distance(orbit[2]) == 0.0 and venv.success_radius == 0.1
    assert venv.distance(orbit[2] + 0.2 / np.sqrt(14)) == pytest.approx(0.2)


@needs_native
def test_curriculum_refuses_a_bad_ladder():
    with pytest.raises(ValueError, match="`radii` must be a non-empty increasing"):
        curriculum.OrbitStartVecEnv(make_vec_env(ENV, CHEAP, 2, 0, info_keys=()), radii=(0.1, 0.01))


@needs_native
def test_orbit_agent_trains_saves_loads_and_reads_the_observation(tmp_path):
    res = _train(tmp_path, "ppo-orbit", env_kwargs={**CHEAP, "steps_per_period": 64})
    agent = SB3Agent(res.out)
    assert agent.deployment is None  # an ordinary policy on the observation
    env = make_env(ENV, {**CHEAP, "steps_per_period": 64})
    obs, _ = env.reset(seed=1_000_000)
    a, _ = agent.predict(obs)
    assert a.shape == (1,)
    assert run_episode(agent, env, seed=1_000_000).length == 256
