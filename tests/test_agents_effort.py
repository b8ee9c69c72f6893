"""The effort ramp: its schedule, the env's effort-weight setter and a run that uses it."""

import numpy as np
import pytest
import yaml

from gear_env._compat import NATIVE_VECTOR
from gear_env.envs.helical_gear import HelicalGearEnv

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402

from agents.learning import effort, schedule  # noqa: E402

needs_native = pytest.mark.skipif(not NATIVE_VECTOR, reason="the native vector env needs Gymnasium 1.x")

ENV = "gear_env/HelicalGear-v0"
CHEAP = {"omega0": 1.2, "max_detuning": 0.01, "variance": 5.22e-5, "steps_per_period": 32,
         "warmup_periods": 20, "reward": "return"}
TINY = {"n_steps": 16, "batch_size": 64, "policy_kwargs": "dict(net_arch=[8])"}


def test_ramp_weight_is_constant_then_linear_then_constant():
    w = effort.ramp_weight
    assert w(0.0, start=0.01, end=0.1) == 0.01 and w(0.5, start=0.01, end=0.1) == 0.01
    assert w(0.7, start=0.01, end=0.1) == pytest.approx(0.055, rel=1e-12)  # half-way
    assert w(0.9, start=0.01, end=0.1) == 0.1 and w(1.0, start=0.01, end=0.1) == 0.1
    assert w(-1.0, start=0.01, end=0.1) == 0.01 and w(3.0, start=0.01, end=0.1) == 0.1
    assert w(0.25, start=0.0, end=1.0, begin=0.0, until=0.5) == pytest.approx(0.5)
    grid = [w(p, start=0.01, end=0.1) for p in np.linspace(0.0, 1.0, 101)]
    assert all(a <= b for a, b in zip(grid, grid[1:], strict=False))


def test_the_ramp_is_validated_in_one_sentence():
    assert effort.check_ramp(None) is None
    assert effort.check_ramp({"end": 0.05}) == {"end": 0.05, "begin": 0.5, "until": 0.9}
    with pytest.raises(ValueError, match="`effort_ramp` must be a mapping with end"):
        effort.check_ramp({"begin": 0.2})
    with pytest.raises(ValueError, match="`effort_ramp` must be a mapping with end"):
        effort.check_ramp(0.1)
    with pytest.raises(ValueError, match="`effort_ramp` keys must be end, begin and until, got "
                                         "start"):
        effort.check_ramp({"end": 0.1, "start": 0.0})
    with pytest.raises(ValueError, match="`effort_ramp.end` must be a finite number >= 0"):
        effort.check_ramp({"end": -1})
    with pytest.raises(ValueError, match="`effort_ramp` must have 0 <= begin < until <= 1, got "
                                         "begin 0.9 and until 0.5"):
        effort.check_ramp({"end": 0.1, "begin": 0.9, "until": 0.5})


def test_a_step_after_set_effort_weight_is_a_fresh_env_with_that_weight_bit_for_bit():
    ramped, fresh = HelicalGearEnv(**CHEAP), HelicalGearEnv(**{**CHEAP, "effort_weight": 0.2})
    o1, _ = ramped.reset(seed=4)
    o2, _ = fresh.reset(seed=4)
    assert np.array_equal(o1, o2)
    ramped.set_effort_weight(0.2)
    assert ramped.config.effort_weight == 0.2 and ramped._core.step_cfg.effort_weight == 0.2
    actions = np.random.default_rng(1).uniform(-1, 1, (40, 1)).astype(np.float32)
    for a in actions:
        s1, s2 = ramped.step(a), fresh.step(a)
        assert np.array_equal(s1[0], s2[0]) and s1[1] == s2[1]
    # the weight is what changed: the same step at the default weight pays less for the action
    base = HelicalGearEnv(**CHEAP)
    base.reset(seed=4)
    big = np.array([1.0], dtype=np.float32)
    low, high = base.step(big)[1], HelicalGearEnv(**{**CHEAP, "effort_weight": 0.2})
    high.reset(seed=4)
    assert high.step(big)[1] == pytest.approx(low - 0.19, abs=1e-12)


def test_set_effort_weight_refuses_a_bad_weight_in_one_sentence():
    env = HelicalGearEnv(**CHEAP)
    with pytest.raises(ValueError, match=r"^`effort_weight` must be a finite number >= 0, got -1.$"):
        env.set_effort_weight(-1)
    assert env.config.effort_weight == 0.01  # a refused weight changes nothing


@needs_native
def test_a_run_with_the_ramp_raises_the_weight_and_records_it(tmp_path):
    from agents.learning.training import train

    seen = []

    class Spy(BaseCallback):
        """Reads the weight the training env steps with at each rollout (after the ramp)."""

        def _on_rollout_start(self):
            native = schedule.native_env(self.training_env)
            seen.append((self.num_timesteps, native.config.effort_weight,
                         native._core.step_cfg.effort_weight))

        def _on_step(self):
            return True

    ramp = {"end": 0.1, "begin": 0.25, "until": 0.75}
    res = train("ppo-obs", env_id=ENV, env_kwargs=CHEAP, out=tmp_path / "ramp", timesteps=640,
                n_envs=4, seed=0, hyperparams={**TINY, "effort_ramp": ramp}, progress_bar=False,
                tensorboard=False, eval_freq=10**9, save_freq=10**9, extra_callbacks=[Spy()])
    steps, weights, core = zip(*seen, strict=True)
    assert weights == core and weights[0] == 0.01 and weights[-1] == 0.1
    for s, w, _ in seen:
        assert w == pytest.approx(effort.ramp_weight(s / 640, start=0.01, **ramp))
    cfg = yaml.safe_load(res.config_path.read_text())
    assert cfg["curriculum"]["effort_ramp"] == {"schedule": "constant, linear, then constant",
                                                "start": 0.01, **ramp}
    assert cfg["learned"] == {"training_reads": "observation", "teacher": None, "hybrid": False}


@needs_native
def test_the_ramp_resumes_at_the_weight_of_the_steps_done(tmp_path):
    """A resumed run starts from the env's own weight and is at the checkpoint's progress."""
    from agents.learning.training import train

    ramp = {"end": 0.1, "begin": 0.0, "until": 1.0}
    common = dict(env_id=ENV, env_kwargs=CHEAP, out=tmp_path / "ramp", n_envs=4, seed=0,
                  hyperparams={**TINY, "effort_ramp": ramp}, progress_bar=False,
                  tensorboard=False, eval_freq=10**9, save_freq=256)
    train("ppo-obs", timesteps=512, **common)
    seen = []

    class Spy(BaseCallback):
        def _on_rollout_start(self):
            seen.append((self.num_timesteps,
                         schedule.native_env(self.training_env).config.effort_weight))

        def _on_step(self):
            return True

    res = train("ppo-obs", timesteps=1024, resume=True, extra_callbacks=[Spy()], **common)
    assert res.resumed_from is not None and seen[0][0] == 512
    assert seen[0][1] == pytest.approx(effort.ramp_weight(512 / 1024, start=0.01, **ramp))
