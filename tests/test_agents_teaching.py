"""Learning from a teacher (issue 27, item 4): BC and DAgger of ogy-delay, DAgger of lqr, RLPD.

Each method trains with a tiny budget, saves in train.py's layout, loads through
``agents.evaluate.SB3Agent`` and is judged in the closed loop, reading only the
observation. The BC / DAgger tests need the ``imitation`` library (installed with
``pip install 'gear-env[imitation]' && pip install --no-deps imitation``, see
agents.teaching.imitation).
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from agents.learning.buffers import DemoMixReplayBuffer
from agents.teaching import train_agent

ENV_ID = "gear_env/Fixed-train-small-v1"
FAST_ENV = {"warmup_periods": 20, "steps_per_period": 32}
# ogy-delay's learning phase shortened (20 episodes instead of 100) for the tests.
OGY = {"episodes": 20}


def _imitate(algo, out, *, timesteps, frame_stack=1, teacher_kwargs=None, resume=False):
    pytest.importorskip("imitation", reason="needs the imitation library (agents.teaching.imitation)")
    return train_agent(algo, env_id=ENV_ID, env_kwargs=FAST_ENV, out=out, timesteps=timesteps,
                       seed=0, progress_bar=False, tensorboard=False, resume=resume,
                       hyperparams={"n_envs": 2, "imitation": {
                           "bc_epochs": 10, "round_steps": 512, "rampdown_rounds": 2,
                           "frame_stack": frame_stack, "teacher_kwargs": teacher_kwargs or {}}})


class _Spy:
    """Records what the agent is given (raw) and what its network is given (stacked, normalised)."""

    def __init__(self, agent):
        self.raw, self.inputs = [], []
        self._agent_predict, self._model_predict = agent.predict, agent.model.predict
        agent.predict = self.agent_predict
        agent.model.predict = self.model_predict

    def agent_predict(self, obs, **kw):
        self.raw.append(np.array(obs, dtype=np.float32))
        return self._agent_predict(obs, **kw)

    def model_predict(self, obs, **kw):
        self.inputs.append(np.array(obs, copy=True))
        return self._model_predict(obs, **kw)


def _judge_reads_only_the_observation(out, *, frame_stack):
    """Judge the saved model with agents.evaluate; its inputs are the env's observations."""
    import gymnasium as gym

    from agents.envs import make_env
    from agents.evaluate import SB3Agent
    from agents.evaluation.scores import evaluate

    class Observed(gym.Wrapper):
        # the main episode's observations (the judge's twin, a deepcopy, keeps its own list;
        # its observations after each renormalisation are recomputed by reobserve)
        record: list

        def reset(self, **kw):
            obs, info = self.env.reset(**kw)
            self.record.append(np.array(obs, dtype=np.float32))
            return obs, info

        def step(self, action):
            out = self.env.step(action)
            self.record.append(np.array(out[0], dtype=np.float32))
            return out

    agent = SB3Agent(out)
    assert agent.frame_stack == frame_stack
    spy = _Spy(agent)
    env = Observed(make_env("gear_env/Fixed-test-small-v1", FAST_ENV))
    env.record = seen = []
    res = evaluate(agent, env=env, episodes=1, seed=1_000_000)
    assert 0.0 <= res.regular_fraction <= 1.0 and np.isfinite(res.mean_return)
    d = env.observation_space.shape[0]
    assert spy.inputs and all(x.shape[-1] == d * frame_stack for x in spy.inputs)
    # the agent is given observation arrays, among them every one of the main episode
    # (all but the last, after its final step) ...
    given = {x.tobytes() for x in spy.raw}
    assert all(x.shape == (d,) for x in spy.raw) and len(seen) > 100
    assert all(x.tobytes() in given for x in seen[:-1])
    # ... and its network the last frame_stack of them (normalised as in training)
    for raw, x in zip(spy.raw, spy.inputs, strict=True):
        newest = x.reshape(frame_stack, d)[-1]
        expected = raw if agent.obs_norm is None else agent.obs_norm.normalize_obs(raw)
        assert np.allclose(newest, expected, rtol=0, atol=1e-6)
    return agent


def test_demo_mix_buffer_batches_are_exactly_half_demonstrations():
    from gymnasium import spaces

    obs_space = spaces.Box(-10, 10, (3,), np.float32)
    act_space = spaces.Box(-1, 1, (1,), np.float32)
    n = 50
    demos = {"obs": np.full((n, 3), 5.0, np.float32), "next_obs": np.full((n, 3), 5.0, np.float32),
             "actions": np.full((n, 1), 0.5, np.float32), "rewards": np.ones(n, np.float32),
             "dones": np.zeros(n, np.float32)}
    buf = DemoMixReplayBuffer(100, obs_space, act_space, device="cpu", n_envs=2, demos=demos)
    for _ in range(40):  # online transitions marked −5
        buf.add(np.full((2, 3), -5.0), np.full((2, 3), -5.0), np.full((2, 1), -0.5),
                np.zeros(2), np.zeros(2), [{}, {}])
    for batch in (256, 7, 1):
        s = buf.sample(batch)
        marks = s.observations[:, 0].numpy()
        assert s.observations.shape[0] == s.actions.shape[0] == s.rewards.shape[0] == batch
        assert int(np.sum(marks == 5.0)) == int(round(0.5 * batch))
        assert int(np.sum(marks == -5.0)) == batch - int(round(0.5 * batch))
        # rows stay aligned: a demonstration's action is the demonstration's
        assert np.all((s.actions[:, 0].numpy() == 0.5) == (marks == 5.0))
    with pytest.raises(ValueError, match="demo_fraction"):
        DemoMixReplayBuffer(10, obs_space, act_space, demos=demos, demo_fraction=1.5)


def test_rlpd_ogy_trains_with_half_demo_batches_saves_loads_and_reads_only_the_observation(tmp_path):
    res = train_agent("rlpd-ogy", env_id=ENV_ID, env_kwargs=FAST_ENV, out=tmp_path / "rlpd",
                      timesteps=256, seed=0, n_envs=2, progress_bar=False, tensorboard=False,
                      eval_freq=10**9,
                      hyperparams={"backend": "sb3", "policy_kwargs": "dict(net_arch=[8])",
                                   "learning_starts": 64, "batch_size": 32, "gradient_steps": 1,
                                   "buffer_size": 1000,
                                   "rlpd": {"demo_episodes": 2, "teacher_kwargs": OGY}})
    cfg = yaml.safe_load(res.config_path.read_text())
    assert cfg["algo"] == "rlpd-ogy" and cfg["env_kwargs"]["reward"] == "return"
    assert cfg["learned"] == {"training_reads": "observation", "teacher": "ogy-delay", "hybrid": False}
    agent = _judge_reads_only_the_observation(res.out, frame_stack=1)
    buf = agent.model.replay_buffer if hasattr(agent.model, "replay_buffer") else None
    assert buf is None or isinstance(buf, DemoMixReplayBuffer)


def test_bc_ogy_trains_saves_loads_and_reads_only_the_observation(tmp_path):
    res = _imitate("bc-ogy", tmp_path / "bc", timesteps=1024, teacher_kwargs=OGY)
    cfg = yaml.safe_load(res.config_path.read_text())
    assert cfg["learned"] == {"training_reads": "observation", "teacher": "ogy-delay", "hybrid": False}
    assert res.num_timesteps >= 1024
    _judge_reads_only_the_observation(res.out, frame_stack=1)


def _teacher_states(teacher_name, *, frame_stack, seed=123, options=None):
    from agents.teaching.demos import collect_demos, make_teacher, make_teacher_venv

    venv = make_teacher_venv(ENV_ID, FAST_ENV, 2, seed, frame_stack=frame_stack)
    teacher = make_teacher(teacher_name, venv, env_id=ENV_ID, env_kwargs=FAST_ENV,
                           options=options or {})
    demos = collect_demos(teacher, venv, episodes=2)
    venv.close()
    return demos


def _errors(model_policy, demos):
    import torch

    from agents.learning.training import algo_class

    obs = torch.as_tensor(demos["obs"])
    with torch.no_grad():
        student = np.clip(model_policy._predict(obs, deterministic=True).numpy(), -1, 1)
    # an untrained policy of the same architecture, for the threshold
    fresh = algo_class("ppo").policy_aliases["MlpPolicy"](
        model_policy.observation_space, model_policy.action_space, lambda _: 1e-3,
        net_arch=model_policy.net_arch, activation_fn=model_policy.activation_fn)
    with torch.no_grad():
        untrained = np.clip(fresh._predict(obs, deterministic=True).numpy(), -1, 1)
    a = demos["actions"]
    return float(np.mean(np.abs(student - a))), float(np.mean(np.abs(untrained - a))), \
        float(np.corrcoef(student[:, 0], a[:, 0])[0, 1])


def test_dagger_ogy_student_approaches_the_teacher_on_the_teachers_own_states(tmp_path):
    from agents.evaluate import SB3Agent

    res = _imitate("dagger-ogy", tmp_path / "dagger", timesteps=2048, teacher_kwargs=OGY)
    cfg = yaml.safe_load(res.config_path.read_text())
    assert cfg["learned"] == {"training_reads": "observation", "teacher": "ogy-delay", "hybrid": False}
    demos = _teacher_states("ogy-delay", frame_stack=1, options=OGY)
    err, err0, corr = _errors(SB3Agent(res.out).model.policy, demos)
    # measured: 0.27 against 0.47 for an untrained policy, correlation 0.84 (untrained −0.39)
    assert err < 0.75 * err0 and corr > 0.6, (err, err0, corr)
    _judge_reads_only_the_observation(res.out, frame_stack=1)


def test_dagger_lqr_student_with_frame_history_reads_only_the_observation(tmp_path):
    from agents.evaluate import SB3Agent

    res = _imitate("dagger-lqr", tmp_path / "lqr", timesteps=1024, frame_stack=2)
    cfg = yaml.safe_load(res.config_path.read_text())
    assert cfg["learned"] == {"training_reads": ["lqr-teacher"], "teacher": "lqr", "hybrid": False}
    assert cfg["frame_stack"] == 2
    demos = _teacher_states("lqr", frame_stack=2)
    err, err0, corr = _errors(SB3Agent(res.out).model.policy, demos)
    assert err < err0, (err, err0, corr)
    _judge_reads_only_the_observation(res.out, frame_stack=2)


def test_sb3_agent_stacks_frames_as_vecframestack_does():
    from stable_baselines3.common.vec_env import DummyVecEnv, VecFrameStack

    from agents.envs import make_env
    from agents.evaluate import SB3Agent

    got = []

    class Model:  # records what SB3Agent hands the network
        def predict(self, obs, **kw):
            got.append(np.array(obs))
            return np.zeros((1, 1), np.float32), None

    agent = SB3Agent.__new__(SB3Agent)  # SB3Agent's stacking alone, without a saved model
    agent.model, agent.obs_norm, agent.recurrent, agent.frame_stack = Model(), None, False, 3
    agent.deployment = None  # no training wrapper that changes what the policy reads
    agent.reset()
    venv = VecFrameStack(DummyVecEnv([lambda: make_env(ENV_ID, FAST_ENV)]), 3)
    venv.seed(5)
    stacked = venv.reset()
    d = stacked.shape[-1] // 3
    for _ in range(4):
        agent.predict(stacked[:, -d:])  # the env's newest observation only
        assert np.array_equal(got[-1], stacked)  # the student's input in training
        stacked, *_ = venv.step(np.zeros((1, 1), np.float32))
    assert not got[0][:, :2 * d].any()  # zeros before the episode's first observation
    venv.close()


def test_a_killed_dagger_run_resumes_from_its_last_finished_round(tmp_path, monkeypatch):
    dagger = pytest.importorskip("imitation.algorithms.dagger", reason="needs the imitation library")

    from agents.evaluate import SB3Agent
    from agents.teaching.imitation import RESUME_FILE

    whole = _imitate("dagger-ogy", tmp_path / "whole", timesteps=1536, teacher_kwargs=OGY)
    rounds = sorted(p.name for p in (tmp_path / "whole" / "dagger" / "demos").iterdir())
    assert rounds == ["round-000", "round-001", "round-002"]

    # killed while round 1 is fitted: its labels are on disk, the saved state is round 0's
    fit = dagger.SimpleDAggerTrainer.extend_and_update
    calls = []

    def killed(self, *args, **kwargs):
        calls.append(self.round_num)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return fit(self, *args, **kwargs)

    monkeypatch.setattr(dagger.SimpleDAggerTrainer, "extend_and_update", killed)
    out = tmp_path / "killed"
    with pytest.raises(KeyboardInterrupt):
        _imitate("dagger-ogy", out, timesteps=1536, teacher_kwargs=OGY)
    assert (out / "dagger" / "demos" / "round-001").is_dir() and not (out / "model.zip").exists()
    monkeypatch.setattr(dagger.SimpleDAggerTrainer, "extend_and_update", fit)

    res = _imitate("dagger-ogy", out, timesteps=1536, teacher_kwargs=OGY, resume=True)
    assert res.resumed_from == out / "dagger" / RESUME_FILE
    assert res.num_timesteps == whole.num_timesteps  # rounds 1 and 2 collected again, once
    assert sorted(p.name for p in (out / "dagger" / "demos").iterdir()) == rounds
    assert yaml.safe_load(res.config_path.read_text())["resumed_from"] == str(res.resumed_from)
    assert SB3Agent(out).model.num_timesteps == whole.num_timesteps

    with pytest.raises(ValueError, match="`resume` needs the saved state of a killed dagger-ogy run"):
        _imitate("dagger-ogy", tmp_path / "none", timesteps=512, teacher_kwargs=OGY, resume=True)


def test_a_resumed_bc_run_refits_on_its_saved_demonstrations(tmp_path, monkeypatch):
    rollout = pytest.importorskip("imitation.data.rollout", reason="needs the imitation library")

    first = _imitate("bc-ogy", tmp_path / "bc", timesteps=512, teacher_kwargs=OGY)
    (tmp_path / "bc" / "model.zip").unlink()  # killed before the model was saved

    def no_teacher(*args, **kwargs):
        raise AssertionError("a resumed BC run ran the teacher again")

    monkeypatch.setattr(rollout, "generate_trajectories", no_teacher)
    res = _imitate("bc-ogy", tmp_path / "bc", timesteps=512, teacher_kwargs=OGY, resume=True)
    assert res.num_timesteps == first.num_timesteps and res.model_path.is_file()
