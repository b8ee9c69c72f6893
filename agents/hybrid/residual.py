"""Residual RL on top of ``ogy-delay``: the agent ``ogy-delay+ppo``.

The env receives ``a = clip(a_base + bound · a_res, -1, 1)``, where ``a_base`` is the
action of the observation-only controller ``ogy-delay``
(:class:`agents.controllers.ogy_delay.OGYDelay`, stateful: it keeps the episode's last
applied actions) fed the env's own observation stream, and ``a_res ∈ [-1, 1]`` is the
SB3 policy's action (Silver et al. 2018, "Residual policy learning"; Johannink et al.
2019, "Residual reinforcement learning for robot control").

- **Bound.** ``bound`` (default ``DEFAULT_BOUND`` = 0.25) is the residual's share of the
  authority: ``|bound · a_res| ≤ 0.25`` action units, a quarter of the ±1 % band on
  the v1 splits, so the residual can refine the base's kicks but never replace them
  with a full-band action of its own.
- **Zero start.** :class:`ResidualActorCriticPolicy` is SB3's ``ActorCriticPolicy``
  with its action-mean layer zeroed after SB3's initialisation, so the deterministic
  residual is exactly 0 before training: the untrained agent *is* ``ogy-delay``
  (``tests/test_agents_hybrid.py`` checks the closed-loop episode bit for bit). A small
  ``log_std_init`` (-2 in ``ogy-delay+ppo.yml``: σ = 0.135 of the residual's range,
  0.034 action units) keeps exploration well inside the bound.
- **Saved and loaded as one agent.** The base is rebuilt at load from ``config.yml``
  (the wrapper's keywords: the base's train split and options), so evaluation runs
  base + residual. ``ogy-delay``'s design is deterministic (seeded learning phase on the
  train split, ``agents.controllers.tuning``), so the base at load is the base the
  residual trained on.

The training reward is the env's (``reward="return"`` in the yml: observation-only), so
the record is ``READS``: observation in training, no teacher, hybrid on ``ogy-delay``.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.vec_env import VecEnvWrapper

from agents.controllers import EnvInfo
from agents.controllers.ogy_delay import DelayOGYDesign, OGYDelay
from agents.envs import make_env
from gear_env import _validate as v

#: What ``ogy-delay+ppo`` reads (issue 27's "learned" record): the env's observation-only
#: reward in training, no teacher, built on ``ogy-delay``.
READS = {"training_reads": "observation", "teacher": None, "hybrid": "ogy-delay"}
#: The residual's share of the action range (see the module docstring).
DEFAULT_BOUND = 0.25


def make_base(train_env_id: str, train_env_kwargs: Mapping[str, Any] | None = None, *,
              options: Mapping[str, Any] | None = None,
              design: DelayOGYDesign | None = None, observation_space=None) -> OGYDelay:
    """The base controller: ``ogy-delay`` for the layout of ``train_env_id``, tuned on it.

    Args:
        train_env_id: The train split (the env the residual trains on).
        train_env_kwargs: Its keywords.
        options: ``OGYDelay`` options (``episodes``, ``radius``, ...).
        design: A design made before (skips the learning phase).
        observation_space: The observation space of the env it will act on (checked).
    """
    kwargs = dict(train_env_kwargs or {})
    env = make_env(train_env_id, kwargs)
    try:
        info = EnvInfo.from_env(env)
        if observation_space is not None and observation_space.shape != env.observation_space.shape:
            raise ValueError(f"`train_env_id` {train_env_id!r} must have the observation of the "
                             f"env the residual acts on, shape {observation_space.shape}, got "
                             f"{env.observation_space.shape}.")
    finally:
        env.close()
    return OGYDelay(info, train_env_id=train_env_id, train_env_kwargs=kwargs, design=design,
                    **dict(options or {}))


def combine(base_action: np.ndarray, residual: np.ndarray, bound: float) -> np.ndarray:
    """``clip(a_base + bound · clip(a_res, -1, 1), -1, 1)`` as float32 (the env's action)."""
    res = np.clip(np.asarray(residual, dtype=np.float32), -1.0, 1.0)
    out = np.asarray(base_action, dtype=np.float32) + np.float32(bound) * res
    return np.clip(out, -1.0, 1.0).astype(np.float32)


class ResidualActorCriticPolicy(ActorCriticPolicy):
    """SB3's ``ActorCriticPolicy`` whose action mean starts at exactly zero.

    The action-mean layer (``action_net``) is zeroed after SB3's own initialisation, so
    before any update the deterministic action is 0 for every observation: the residual
    agent starts as its base controller. Everything else (the value net, the
    log-standard deviation ``log_std_init``, the optimiser) is SB3's.
    """

    def _build(self, lr_schedule) -> None:
        super()._build(lr_schedule)
        with torch.no_grad():
            self.action_net.weight.zero_()
            self.action_net.bias.zero_()


class ResidualVecEnv(VecEnvWrapper):
    """SB3 ``VecEnv`` wrapper: the policy's action is a bounded residual on ``ogy-delay``.

    The zoo's ``vec_env_wrapper`` entry of ``ogy-delay+ppo.yml`` names it with its
    keywords; ``agents.learning.training`` applies it to the training and the
    EvalCallback envs, below VecMonitor and VecNormalize, so the base reads the raw
    observation and the policy its normalised copy.

    Args:
        venv: The train split's vector env (SB3 adapter of the native vector env).
        train_env_id: The train split's id (the base tunes there).
        train_env_kwargs: Its keywords (those of the training run).
        bound: The residual's share of the action range, in (0, 1].
        base_options: ``OGYDelay`` options.
    """

    def __init__(self, venv, *, train_env_id: str, train_env_kwargs=None,
                 bound: float = DEFAULT_BOUND, base_options=None):
        super().__init__(venv)
        self.bound = v.in_range("bound", bound, 0.0, 1.0)
        if self.bound == 0.0:
            raise ValueError("`bound` must be > 0 (the residual's share of the band), got 0.")
        self.base = make_base(train_env_id, train_env_kwargs, options=base_options,
                              observation_space=venv.observation_space)
        self._obs: np.ndarray | None = None
        self._base_actions: np.ndarray | None = None

    @classmethod
    def deployment(cls, agent, *, train_env_id: str, train_env_kwargs=None,
                   bound: float = DEFAULT_BOUND, base_options=None) -> ResidualDeployment:
        """The trained agent acting on raw observations (``agents.evaluate.SB3Agent``)."""
        base = make_base(train_env_id, train_env_kwargs, options=base_options)
        return ResidualDeployment(agent, base, bound)

    def reset(self):
        """Reset every sub-env; the base starts a new episode."""
        obs = self.venv.reset()
        self.base.reset()
        self._obs = np.asarray(obs)
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """The base acts on the last observation; the residual is added to its action."""
        base, _ = self.base.predict(self._obs)
        self._base_actions = base
        self.venv.step_async(combine(base, actions, self.bound))

    def step_wait(self):
        """Step; the base forgets the actions of every sub-env whose episode ended."""
        obs, rewards, dones, infos = self.venv.step_wait()
        if np.any(dones):
            # Before a new episode's first step the warm-up ran uncontrolled (u = 0),
            # as OGYDelay assumes at its own reset.
            memory = [np.array(m, dtype=np.float64, copy=True) for m in self.base.memory]
            for m in memory:
                m[np.asarray(dones, dtype=bool)] = 0.0
            self.base.memory = memory
        self._obs = np.asarray(obs)
        return obs, rewards, dones, infos


class ResidualDeployment:
    """Base + residual on raw observations, for the closed-loop judge.

    ``predict(obs)`` is ``combine(ogy-delay(obs), policy(normalised obs), bound)``; the
    policy sees the observation exactly as in training (the run's VecNormalize
    statistics), the base the raw one. ``reset`` starts the base's episode, ``for_twin``
    gives the judge's twin its own base (its own action memory).
    """

    def __init__(self, agent, base: OGYDelay, bound: float):
        self.agent = agent
        self.base = base
        self.bound = float(bound)

    def predict(self, observation, deterministic: bool = True):
        """``(action, None)`` for one observation or a batch."""
        obs = np.asarray(observation, dtype=np.float32)
        base, _ = self.base.predict(obs)
        res, _ = self.agent.model.predict(self.agent.normalize(obs), deterministic=deterministic)
        return combine(base, res, self.bound), None

    def reset(self) -> None:
        """A new episode for the base."""
        self.base.reset()

    def for_twin(self, agent) -> ResidualDeployment:
        """The deployment of the judge's twin: the same policy, a copy of the base."""
        twin = copy.copy(self)
        twin.agent = agent
        twin.base = self.base.for_twin(None)
        return twin

    def describe(self) -> dict[str, Any]:
        """The base and the bound, for the results page."""
        return {"base": self.base.describe(), "bound": self.bound}
