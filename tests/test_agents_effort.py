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


class WeightSpy(BaseCallback):
    """Appends (steps, config weight, step core weight) at each rollout, after the schedule."""

    def __init__(self, seen: list):
        super().__init__()
        self.seen = seen

    def _on_rollout_start(self):
        native = schedule.native_env(self.training_env)
        self.seen.append((self.num_timesteps, native.config.effort_weight,
                          native._core.step_cfg.effort_weight))

    def _on_step(self):
        return True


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
    ramp = {"end": 0.1, "begin": 0.25, "until": 0.75}
    res = train("ppo-obs", env_id=ENV, env_kwargs=CHEAP, out=tmp_path / "ramp", timesteps=640,
                n_envs=4, seed=0, hyperparams={**TINY, "effort_ramp": ramp}, progress_bar=False,
                tensorboard=False, eval_freq=10**9, save_freq=10**9,
                extra_callbacks=[WeightSpy(seen)])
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
    res = train("ppo-obs", timesteps=1024, resume=True, extra_callbacks=[WeightSpy(seen)],
                **common)
    assert res.resumed_from is not None and seen[0][0] == 512
    assert seen[0][1] == pytest.approx(effort.ramp_weight(512 / 1024, start=0.01, **ramp))


# ---- the adaptive (hold-constrained) weight ------------------------------------------------

def test_adapt_step_rises_at_the_best_residual_holds_at_the_limit_and_falls_beyond():
    kw = dict(slack=0.1, rate=1.5, env_steps=10_000, start=0.01, max_weight=1.0)
    up = effort.adapt_step(0.05, 0.02, 0.02, **kw)
    assert up == pytest.approx(0.05 * np.exp(0.15), rel=1e-12)  # full rate: g = +1
    assert effort.adapt_step(0.05, 0.022, 0.02, **kw) == pytest.approx(0.05)  # at the limit
    down = effort.adapt_step(0.05, 0.03, 0.02, **kw)  # far beyond: g clipped to -1
    assert down == pytest.approx(0.05 * np.exp(-0.15), rel=1e-12)
    half = effort.adapt_step(0.05, 0.021, 0.02, **kw)  # half-way to the limit: g = 1/2
    assert half == pytest.approx(0.05 * np.exp(0.075), rel=1e-12)
    assert effort.adapt_step(0.011, 0.05, 0.02, **kw) == 0.01  # never below the env's own
    assert effort.adapt_step(0.99, 0.02, 0.02, **kw) == 1.0  # never above max_weight


def test_the_adaptive_weight_is_validated_in_one_sentence():
    assert effort.check_adapt(None) is None
    assert effort.check_adapt({}) == effort.ADAPT_DEFAULTS
    assert effort.check_adapt({"slack": 0.2})["slack"] == 0.2
    with pytest.raises(ValueError, match="`effort_adapt` must be a mapping of slack, rate"):
        effort.check_adapt(0.1)
    with pytest.raises(ValueError, match="`effort_adapt` keys must be among slack, .*, got end"):
        effort.check_adapt({"end": 0.1})
    with pytest.raises(ValueError, match="`effort_adapt.slack` must be a finite number > 0"):
        effort.check_adapt({"slack": 0})
    with pytest.raises(ValueError, match="`effort_adapt.window` must be an integer >= 1"):
        effort.check_adapt({"window": 0})
    with pytest.raises(ValueError, match="`effort_adapt` must have 0 <= begin < until <= 1, got "
                                         "begin 0.8 and until 0.5"):
        effort.check_adapt({"begin": 0.8, "until": 0.5})


ADAPT = {"begin": 0.25, "until": 0.75, "window": 16, "rate": 200.0}


def _adapt_run(tmp_path, timesteps, seen, adapt=ADAPT, **kw):
    from agents.learning.training import train

    return train("ppo-obs", env_id=ENV, env_kwargs=CHEAP, out=tmp_path / "adapt",
                 timesteps=timesteps, n_envs=4, seed=0,
                 hyperparams={**TINY, "effort_adapt": adapt}, progress_bar=False,
                 tensorboard=False, eval_freq=10**9, extra_callbacks=[WeightSpy(seen)], **kw)


@needs_native
def test_a_run_with_the_adaptive_weight_moves_it_only_in_its_window_and_records_it(tmp_path):
    seen = []
    res = _adapt_run(tmp_path, 1280, seen, save_freq=320)
    steps, weights, core = zip(*seen, strict=True)
    assert weights == core
    before = [w for s, w, _ in seen if s < 0.25 * 1280]
    inside = [w for s, w, _ in seen if 0.25 * 1280 + 64 < s < 0.75 * 1280]
    after = [w for s, w, _ in seen if s > 0.75 * 1280 + 64]
    assert set(before) == {0.01}
    assert len(set(inside)) > 1 and all(0.01 <= w <= 1.0 for w in inside)
    assert len(set(after)) == 1  # frozen where the window left it
    cfg = yaml.safe_load(res.config_path.read_text())
    assert cfg["curriculum"]["effort_adapt"]["start"] == 0.01
    assert cfg["curriculum"]["effort_adapt"]["rate"] == 200.0
    assert cfg["learned"] == {"training_reads": "observation", "teacher": None, "hybrid": False}
    import json

    state = json.loads((tmp_path / "adapt" / "checkpoints" / "effort_adapt_640_steps.json")
                       .read_text())
    assert len(state["window"]) == 16 and state["best"] > 0


@needs_native
def test_the_saved_state_is_strict_json_before_the_window_first_fills(tmp_path):
    seen = []
    _adapt_run(tmp_path, 320, seen, save_freq=320, adapt={**ADAPT, "window": 10_000})
    text = (tmp_path / "adapt" / "checkpoints" / "effort_adapt_320_steps.json").read_text()
    assert '"best": null' in text and "Infinity" not in text  # no best yet: null
    assert {w for _, w, _ in seen} == {0.01}  # and no update without a full window


@needs_native
def test_the_adaptive_weight_resumes_from_the_state_beside_the_checkpoint(tmp_path):
    import json

    first = []
    _adapt_run(tmp_path, 640, first, save_freq=320)
    saved = json.loads((tmp_path / "adapt" / "checkpoints" / "effort_adapt_640_steps.json")
                       .read_text())
    seen = []
    res = _adapt_run(tmp_path, 1280, seen, save_freq=320, resume=True)
    assert res.resumed_from is not None and seen[0][0] == 640
    assert seen[0][1] == pytest.approx(saved["weight"])  # the run continues its own weight
    (tmp_path / "adapt" / "checkpoints" / "effort_adapt_1280_steps.json").unlink()
    with pytest.raises(ValueError, match="`resume` needs the effort weight's state"):
        _adapt_run(tmp_path, 1600, [], save_freq=320, resume=True)


def test_the_adaptive_weight_refuses_another_reward_and_a_second_effort_schedule():
    from agents.learning import zoo

    with pytest.raises(ValueError, match="`effort_ramp` and `effort_adapt` both set"):
        zoo.split_hyperparams({"n_timesteps": 10, "effort_ramp": {"end": 0.1},
                               "effort_adapt": {}}, 1)
    cb = effort.EffortAdapt(100)
    env = HelicalGearEnv(**{**CHEAP, "reward": "dispersion"})
    with pytest.raises(ValueError, match="needs the env's reward='return', got "
                                         "reward='dispersion'"):
        cb.read_env(env)


def test_a_schedule_without_the_native_vector_env_is_refused_in_one_sentence(tmp_path, monkeypatch):
    # Gymnasium 0.29's path, on any line: SB3's DummyVecEnv has no setter of the weight.
    from gear_env.envs import sb3 as gear_sb3

    monkeypatch.setattr(gear_sb3, "NATIVE_VECTOR", False)
    with pytest.raises(ValueError, match=r"^`effort_adapt` sets the train env's own setting .* got "
                                         r"GearDummyVecEnv; Gymnasium 0.29 has none .* needs "
                                         r"Gymnasium 1.x\.$"):
        _adapt_run(tmp_path, 256, [])


def test_the_guard_lets_the_weight_fall_after_the_window_and_never_rise():
    for guard, beyond, at_best in ((False, 0.2, 0.2), (True, 0.2 * np.exp(-1.5 * 100 / 1e5), None)):
        cb = effort.EffortAdapt(1000, window=4, guard=guard)
        cb.start, cb.weight_now, cb.best, cb._last_update = 0.01, 0.2, 0.02, 800
        cb._window.extend([0.03] * 4)  # far beyond the limit 0.022: g = -1
        cb.num_timesteps = 900  # progress 0.9, after `until`
        assert cb.value() == pytest.approx(beyond, rel=1e-12)
        fallen = cb.weight_now
        cb._window.extend([0.02] * 4)  # back at its best: g = +1, and no rise after `until`
        cb.num_timesteps = 1000
        assert cb.value() == (at_best if at_best is not None else fallen)
    assert effort.check_adapt({"guard": True})["guard"] is True
    with pytest.raises(ValueError, match="`effort_adapt.guard` must be true or false, got 'yes'"):
        effort.check_adapt({"guard": "yes"})
