"""ppo-band's authority curriculum: the schedule, the env's band setter and the agent."""

import math

import numpy as np
import pytest
import yaml

from gear_env._compat import NATIVE_VECTOR
from gear_env.envs.helical_gear import HelicalGearEnv

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402

from agents.envs import RL_METHODS, make_env  # noqa: E402
from agents.evaluate import SB3Agent  # noqa: E402
from agents.evaluation.judge import run_episode  # noqa: E402
from agents.learning import authority, from_scratch, schedule  # noqa: E402
from agents.learning.learned import learned_record  # noqa: E402
from agents.learning.zoo import load_hyperparams  # noqa: E402

needs_native = pytest.mark.skipif(not NATIVE_VECTOR, reason="the native vector env needs Gymnasium 1.x")

ENV = "gear_env/HelicalGear-v0"
CHEAP = {"omega0": 1.2, "variance": 5.22e-5, "steps_per_period": 32, "warmup_periods": 20}
TINY = {"n_steps": 16, "batch_size": 64, "policy_kwargs": "dict(net_arch=[8])"}


# ----------------------------------------------------------------------------- the schedule

def test_band_factor_starts_wide_narrows_geometrically_and_ends_at_the_task_band():
    f = authority.band_factor
    assert f(0.0) == 5.0 and f(0.6) == 1.0 and f(1.0) == 1.0 and f(0.8) == 1.0
    assert f(0.3) == pytest.approx(math.sqrt(5.0), rel=1e-12)  # geometric: half-way in log
    grid = np.linspace(0.0, 1.0, 201)
    values = [f(p) for p in grid]
    assert all(a >= b for a, b in zip(values, values[1:], strict=False))  # monotone
    assert f(-0.5) == 5.0 and f(2.0) == 1.0  # progress is clipped to [0, 1]
    assert f(0.25, start_factor=3.0, narrow_share=0.5) == pytest.approx(math.sqrt(3.0))
    assert f(0.7, start_factor=1.0) == 1.0 and f(0.0, start_factor=1.0) == 1.0


def test_the_schedule_is_validated_in_one_sentence():
    assert authority.check_schedule(None) is None
    assert authority.check_schedule({}) == {"start_factor": 5.0, "narrow_share": 0.6}
    with pytest.raises(ValueError, match=r"`authority.start_factor` must be a number >= 1"):
        authority.check_schedule({"start_factor": 0.5})
    with pytest.raises(ValueError, match=r"`authority.narrow_share` must be in \(0, 1\], got 1.5"):
        authority.check_schedule({"narrow_share": 1.5})
    with pytest.raises(ValueError, match="`authority.narrow_share` must be a finite number > 0"):
        authority.check_schedule({"narrow_share": 0})
    with pytest.raises(ValueError, match="`authority` keys must be start_factor and narrow_share, "
                                         "got start"):
        authority.check_schedule({"start": 5})
    with pytest.raises(ValueError, match="`authority` must be a mapping"):
        authority.check_schedule(5)


# ----------------------------------------------------------------------------- the setter

def _rollout(env, n_steps, actions):
    out = []
    for t in range(n_steps):
        out.append(env.step(actions[t]))
    return out


@needs_native
@pytest.mark.parametrize("control,key,task,wide", [("frequency", "max_detuning", 0.01, 0.05),
                                                    ("damping", "max_damping", 0.005, 0.025)])
def test_a_step_after_set_authority_is_a_fresh_env_at_that_band_bit_for_bit(control, key, task,
                                                                            wide):
    from gear_env.envs.vector import HelicalGearVectorEnv

    kw = {**CHEAP, "control": control}
    narrowed = HelicalGearVectorEnv(3, **kw, **{key: task})
    fresh = HelicalGearVectorEnv(3, **kw, **{key: wide})
    o1, _ = narrowed.reset(seed=5)
    o2, _ = fresh.reset(seed=5)
    assert np.array_equal(o1, o2)  # the warm-up does not read the band
    narrowed.set_authority(**{key: wide})
    assert getattr(narrowed.config, key) == wide
    assert narrowed._core.step_cfg.max_det == fresh._core.step_cfg.max_det
    assert narrowed._core.step_cfg.max_damp == fresh._core.step_cfg.max_damp
    actions = np.random.default_rng(0).uniform(-1, 1, (300, 3, 1)).astype(np.float32)
    # 300 steps: past the 256-step limit, so the autoresets are compared too
    for (a1, a2) in zip(_rollout(narrowed, 300, actions), _rollout(fresh, 300, actions),
                        strict=True):
        for x, y in zip(a1[:4], a2[:4], strict=True):
            assert np.array_equal(x, y)
        assert np.array_equal(a1[4]["omega"], a2[4]["omega"])
    # and back: the task band again, same bits as an env built there
    back = HelicalGearVectorEnv(3, **kw, **{key: task})
    back.reset(seed=7)
    narrowed.reset(seed=7)
    narrowed.set_authority(**{key: task})
    for (a1, a2) in zip(_rollout(narrowed, 20, actions), _rollout(back, 20, actions), strict=True):
        assert np.array_equal(a1[0], a2[0]) and np.array_equal(a1[1], a2[1])


def test_the_single_env_has_the_same_setter_and_the_action_is_relative_to_the_band():
    env = HelicalGearEnv(**{**CHEAP, "variance": 0.0}, max_detuning=0.01)  # ω is the command
    env.reset(seed=3)
    env.set_authority(max_detuning=0.04)
    _, _, _, _, info = env.step(np.array([1.0], dtype=np.float32))
    assert info["omega"] == pytest.approx(1.2 * 1.04)  # a = 1 is the top of the current band
    env.set_authority(max_detuning=0.01)
    _, _, _, _, info = env.step(np.array([1.0], dtype=np.float32))
    assert info["omega"] == pytest.approx(1.2 * 1.01)
    env.set_authority()  # nothing asked, nothing changed
    assert env.config.max_detuning == 0.01 and env._core.step_cfg.max_det == 0.01


def test_set_authority_refuses_a_bad_band_in_one_sentence():
    env = HelicalGearEnv(**CHEAP)
    with pytest.raises(ValueError, match=r"^`max_detuning` must be between 0.0 and 0.9, got 2.0.$"):
        env.set_authority(max_detuning=2.0)
    with pytest.raises(ValueError, match=r"^`max_damping` must be between 0.0 and 20.0, got -1.$"):
        env.set_authority(max_damping=-1)
    with pytest.raises(ValueError, match="`max_detuning` must be a number, got 'wide'"):
        env.set_authority(max_detuning="wide")
    assert env.config.max_detuning == 0.05  # a refused band changes nothing


def test_the_curriculum_refuses_an_env_without_the_setter():
    from stable_baselines3.common.vec_env import DummyVecEnv

    venv = DummyVecEnv([lambda: make_env(ENV, CHEAP)])
    with pytest.raises(ValueError, match=r"^a schedule sets the train env's own setting .* "
                                         r"got DummyVecEnv; .* needs Gymnasium 1.x\.$"):
        schedule.native_env(venv)


# ----------------------------------------------------------------------------- the agent

def test_ppo_band_is_ppo_obs_plus_the_curriculum_and_reads_the_observation():
    assert authority.NAMES == {"ppo-band": "ppo", "ppo-band-lyap": "ppo"}
    assert all(RL_METHODS[name] == algo for name, algo in authority.NAMES.items())
    for split in ("Fixed", "Windows", "Sensing", "Damping"):
        env_id = f"gear_env/{split}-train-small-v1"
        band, obs = load_hyperparams("ppo-band", env_id), load_hyperparams("ppo-obs", env_id)
        assert band.pop("authority") == {"start_factor": 5.0, "narrow_share": 0.6}
        assert band == obs  # the curriculum is the only difference
        from_scratch.check_observation_only("ppo-band", band)
        assert authority.READS == learned_record("ppo-band", band["env_kwargs"])
        lyap, ppo = load_hyperparams("ppo-band-lyap", env_id), load_hyperparams("ppo", env_id)
        assert lyap.pop("authority") == {"start_factor": 5.0, "narrow_share": 0.6}
        assert lyap == ppo  # the privileged reference: ppo.yml with the same curriculum
        assert authority.PRIVILEGED_READS == learned_record("ppo-band-lyap", lyap["env_kwargs"])


@needs_native
def test_ppo_band_trains_narrows_saves_loads_and_deploys_at_the_task_band(tmp_path):
    from agents.learning.training import train

    seen = []

    class Spy(BaseCallback):
        """Reads the band the training env steps with at each rollout (after the curriculum)."""

        def _on_rollout_start(self):
            native = schedule.native_env(self.training_env)
            seen.append((self.num_timesteps, native.config.max_detuning,
                         native._core.step_cfg.max_det))

        def _on_step(self):
            return True

    res = train("ppo-band", env_id=ENV, env_kwargs={**CHEAP, "max_detuning": 0.01},
                out=tmp_path / "band", timesteps=640, n_envs=4, seed=0, hyperparams=TINY,
                progress_bar=False, tensorboard=False, eval_freq=10**9, save_freq=10**9,
                extra_callbacks=[Spy()])
    assert res.num_timesteps >= 640
    steps, bands, core = zip(*seen, strict=True)
    assert bands == core  # config and step core agree
    assert bands[0] == pytest.approx(0.05) and bands[-1] == 0.01
    assert all(a >= b for a, b in zip(bands, bands[1:], strict=False))
    for s, b, _ in seen:
        assert b == pytest.approx(0.01 * authority.band_factor(s / 640))
    cfg = yaml.safe_load(res.config_path.read_text())
    assert cfg["curriculum"]["authority"]["start"] == {"max_detuning": pytest.approx(0.05)}
    assert cfg["curriculum"]["authority"]["end"] == {"max_detuning": 0.01}
    assert cfg["env_kwargs"]["max_detuning"] == 0.01  # deployment reads the task's band
    assert cfg["learned"] == {"training_reads": "observation", "teacher": None, "hybrid": False}

    agent = SB3Agent(res.out)
    assert agent.deployment is None and agent.config["algo"] == "ppo-band"
    env = make_env(ENV, {**CHEAP, "max_detuning": 0.01, "reward": "return"})
    obs, _ = env.reset(seed=1_000_000)
    assert agent.model.observation_space.shape == obs.shape  # the observation, nothing else
    a, _ = agent.predict(obs)
    assert a.shape == (1,) and np.all(np.abs(a) <= 1.0)
    assert run_episode(agent, env, seed=1_000_000).length == 256


@needs_native
def test_the_curriculum_resumes_at_the_band_of_the_steps_done(tmp_path):
    """A resumed run's first rollout is at the band of the checkpoint's progress."""
    from agents.learning.training import train

    common = dict(env_id=ENV, env_kwargs={**CHEAP, "max_detuning": 0.01},
                  out=tmp_path / "band", timesteps=512, n_envs=4, seed=0, hyperparams=TINY,
                  progress_bar=False, tensorboard=False, eval_freq=10**9)
    train("ppo-band", save_freq=256, **common)
    seen = []

    class Spy(BaseCallback):
        def _on_rollout_start(self):
            seen.append((self.num_timesteps, schedule.native_env(self.training_env)
                         .config.max_detuning))

        def _on_step(self):
            return True

    res = train("ppo-band", save_freq=256, resume=True, timesteps=1024,
                **{k: x for k, x in common.items() if k != "timesteps"}, extra_callbacks=[Spy()])
    assert res.resumed_from is not None and seen[0][0] == 512
    assert seen[0][1] == pytest.approx(0.01 * authority.band_factor(512 / 1024))
