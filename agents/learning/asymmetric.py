"""Asymmetric actor-critic PPO (Pinto et al. 2018): the agent ``ppo-asym``.

In training the critic reads the env's true 14-state beside the observation; the actor
reads only the observation. At deployment only the actor acts, so the agent reads the
observation only; the privilege is the critic's input in training, hence the record
``READS = {"training_reads": ["state-critic"], ...}``.

- :class:`StateObservationVecEnv` (the zoo's ``vec_env_wrapper`` of ``ppo-asym.yml``)
  turns the vector env's observation into ``Dict(obs=Box(obs_dim), state=Box(14))``, the
  state being the env's ``info["state"]`` (the 14 states at the end of the step; for a
  finished episode the final one, for SB3's bootstrap on truncation).
- :class:`AsymmetricActorCriticPolicy` is SB3's ``MultiInputActorCriticPolicy`` with
  ``share_features_extractor=False``, the actor's features extractor reading the key
  ``"obs"`` only and the critic's ``"obs"`` and ``"state"`` (:class:`KeysExtractor`),
  and an actor MLP and a critic MLP each sized to its own input.
- :class:`StateObservationVecEnv.deployment` acts on a raw observation: it fills the
  state with zeros (the actor never reads it; ``tests/test_agents_privileged_training.py``
  checks the action is the same for any state) and normalises as in training.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.policies import MultiInputActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, MlpExtractor
from stable_baselines3.common.vec_env import VecEnvWrapper
from torch import nn

from gear_env import dynamics as dyn

#: What ``ppo-asym`` reads in training (issue 27's "learned" record).
READS = {"training_reads": ["state-critic"], "teacher": None, "hybrid": False}
#: The Dict keys: the env's observation, the privileged true state.
OBS_KEY, STATE_KEY = "obs", "state"
ACTOR_KEYS, CRITIC_KEYS = (OBS_KEY,), (OBS_KEY, STATE_KEY)
#: A bound on the true state for its Box (the env's divergence limit, |x| ≤ 1e3).
STATE_BOUND = 1e3


class StateObservationVecEnv(VecEnvWrapper):
    """The observation as ``{"obs": observation, "state": true 14-state}`` (training only).

    Args:
        venv: The SB3 adapter of the gear's vector env (``GearSB3VecEnv`` or its
            fallback); the wrapper adds ``"state"`` to the info keys it copies.
    """

    def __init__(self, venv):
        keys = getattr(venv, "info_keys", ())
        if keys is not None:
            venv.info_keys = type(keys)((*keys, "state")) if not isinstance(keys, frozenset) \
                else keys | {"state"}
        space = gym.spaces.Dict({
            OBS_KEY: venv.observation_space,
            STATE_KEY: gym.spaces.Box(-STATE_BOUND, STATE_BOUND, shape=(dyn.N_STATE,),
                                      dtype=np.float32)})
        super().__init__(venv, observation_space=space)

    def _dict(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        # The native adapter returns the vector env's (n, 14) once per sub-env, SB3's
        # DummyVecEnv fallback each sub-env's (14,).
        state = np.asarray(self.venv.get_attr("state"), dtype=np.float64)
        state = state[0] if state.ndim == 3 else state
        return {OBS_KEY: np.asarray(obs),
                STATE_KEY: np.clip(state, -STATE_BOUND, STATE_BOUND).astype(np.float32)}

    def reset(self):
        """Reset; the state beside each first observation."""
        return self._dict(self.venv.reset())

    def step_wait(self):
        """Step; a finished episode's terminal observation gets its final state."""
        obs, rewards, dones, infos = self.venv.step_wait()
        for i in np.flatnonzero(dones):
            if "terminal_observation" in infos[i]:
                infos[i]["terminal_observation"] = {
                    OBS_KEY: infos[i]["terminal_observation"],
                    STATE_KEY: np.clip(infos[i]["state"], -STATE_BOUND,
                                       STATE_BOUND).astype(np.float32)}
        # After an autoreset the info is the finished episode's; the new episode's state is
        # the vector env's own (the observation is the new episode's too).
        return self._dict(obs), rewards, dones, infos

    @classmethod
    def deployment(cls, agent) -> ObservationOnlyDeployment:
        """The trained actor on raw observations (``agents.evaluate.SB3Agent``)."""
        return ObservationOnlyDeployment(agent)


class ObservationOnlyDeployment:
    """The actor of an asymmetric policy acting on the env's observation alone.

    The Dict the policy was built for gets a zero state: the actor's features extractor
    reads ``"obs"`` only, so the zeros never reach the action.
    """

    def __init__(self, agent):
        self.agent = agent

    def predict(self, observation, deterministic: bool = True):
        """``(action, None)`` for one observation or a batch."""
        obs = np.asarray(observation, dtype=np.float32)
        state = np.zeros((*obs.shape[:-1], dyn.N_STATE), dtype=np.float32)
        x = self.agent.normalize({OBS_KEY: obs, STATE_KEY: state})
        return self.agent.model.predict(x, deterministic=deterministic)

    def reset(self) -> None:
        """Nothing to reset (a feed-forward actor)."""

    def for_twin(self, agent) -> ObservationOnlyDeployment:
        """The same actor for the judge's twin."""
        return ObservationOnlyDeployment(agent)

    def describe(self) -> dict[str, Any]:
        """What the deployed policy reads."""
        return {"deployed_reads": "observation", "actor_keys": list(ACTOR_KEYS)}


class KeysExtractor(BaseFeaturesExtractor):
    """The named keys of a Dict observation, flattened and concatenated (in ``keys`` order)."""

    def __init__(self, observation_space: gym.spaces.Dict, keys=ACTOR_KEYS):
        self.keys = tuple(keys)
        missing = [k for k in self.keys if k not in observation_space.spaces]
        if missing:
            raise ValueError(f"`keys` must be keys of the observation {list(observation_space)}, "
                             f"got {list(self.keys)}.")
        dim = int(sum(np.prod(observation_space[k].shape) for k in self.keys))
        super().__init__(observation_space, features_dim=dim)

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        """Concatenate the keys' flattened tensors."""
        return torch.cat([torch.flatten(observations[k], start_dim=1) for k in self.keys], dim=1)


class _TwoMlps(nn.Module):
    """SB3's ``MlpExtractor`` twice: the actor's on its features, the critic's on its own."""

    def __init__(self, pi_dim: int, vf_dim: int, net_arch, activation_fn, device):
        super().__init__()
        self.pi = MlpExtractor(pi_dim, net_arch=net_arch, activation_fn=activation_fn, device=device)
        self.vf = MlpExtractor(vf_dim, net_arch=net_arch, activation_fn=activation_fn, device=device)
        self.latent_dim_pi = self.pi.latent_dim_pi
        self.latent_dim_vf = self.vf.latent_dim_vf

    def forward(self, features):  # pragma: no cover - the policy never shares features
        raise RuntimeError("the asymmetric policy has separate actor and critic features")

    def forward_actor(self, features: torch.Tensor) -> torch.Tensor:
        """The actor's latent."""
        return self.pi.forward_actor(features)

    def forward_critic(self, features: torch.Tensor) -> torch.Tensor:
        """The critic's latent."""
        return self.vf.forward_critic(features)


class AsymmetricActorCriticPolicy(MultiInputActorCriticPolicy):
    """SB3's multi-input actor-critic with an observation-only actor and a state-reading critic.

    Args:
        observation_space: ``Dict(obs=..., state=...)`` (:class:`StateObservationVecEnv`).
        action_space: The env's.
        lr_schedule: SB3's.
        actor_keys: Keys the actor reads (default ``("obs",)``).
        critic_keys: Keys the critic reads (default ``("obs", "state")``).
        **kwargs: ``MultiInputActorCriticPolicy``'s other keywords (``net_arch``,
            ``log_std_init``, ``activation_fn``, ...); ``share_features_extractor`` is
            always False.
    """

    def __init__(self, observation_space, action_space, lr_schedule, *, actor_keys=ACTOR_KEYS,
                 critic_keys=CRITIC_KEYS, **kwargs):
        self.actor_keys, self.critic_keys = tuple(actor_keys), tuple(critic_keys)
        if STATE_KEY in self.actor_keys:
            raise ValueError(f"`actor_keys` must not include {STATE_KEY!r} (the actor is "
                             f"deployed on the observation alone), got {list(actor_keys)}.")
        kwargs["share_features_extractor"] = False
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)

    def _build(self, lr_schedule) -> None:
        # Called by ActorCriticPolicy.__init__ once both extractors exist: replace them by
        # the key-selecting ones before the networks and the optimiser are built.
        self.pi_features_extractor = KeysExtractor(self.observation_space, self.actor_keys)
        self.vf_features_extractor = KeysExtractor(self.observation_space, self.critic_keys)
        self.features_extractor = self.pi_features_extractor
        self.features_dim = self.pi_features_extractor.features_dim
        super()._build(lr_schedule)

    def _build_mlp_extractor(self) -> None:
        self.mlp_extractor = _TwoMlps(self.pi_features_extractor.features_dim,
                                      self.vf_features_extractor.features_dim,
                                      self.net_arch, self.activation_fn, self.device)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(actor_keys=self.actor_keys, critic_keys=self.critic_keys)
        data.pop("share_features_extractor", None)
        return data
