"""Replay buffers for learning from demonstrations: :class:`DemoMixReplayBuffer` (RLPD).

SB3's extension point: an off-policy algorithm takes ``replay_buffer_class`` and
``replay_buffer_kwargs``; ``rlpd-ogy`` (``agents.teaching.rlpd``) passes this class with
the teacher's demonstrations (``agents.teaching.demos.collect_demos``).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import torch as th
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.type_aliases import ReplayBufferSamples

from gear_env import _validate as v


class DemoMixReplayBuffer(ReplayBuffer):
    """A replay buffer whose every batch is ``demo_fraction`` demonstrations (RLPD).

    Ball et al. (2023), "Efficient Online Reinforcement Learning with Offline Data":
    sample each batch symmetrically, half from the offline (demonstration) data and
    half from the online buffer. The demonstrations sit in a second, fixed
    ``ReplayBuffer``; both halves are normalised by the same ``env`` (VecNormalize),
    since SB3 stores the original observations.

    Args:
        demos: :func:`collect_demos`'s arrays.
        demo_fraction: Share of each batch drawn from the demonstrations (0.5).
        Other arguments: those of ``ReplayBuffer``.
    """

    def __init__(self, buffer_size, observation_space, action_space, device="auto", n_envs=1,
                 optimize_memory_usage=False, handle_timeout_termination=True, *,
                 demos: Mapping[str, np.ndarray], demo_fraction: float = 0.5):
        super().__init__(buffer_size, observation_space, action_space, device=device,
                         n_envs=n_envs, optimize_memory_usage=optimize_memory_usage,
                         handle_timeout_termination=handle_timeout_termination)
        self.demo_fraction = v.in_range("demo_fraction", demo_fraction, 0.0, 1.0)
        size = int(np.asarray(demos["obs"]).shape[0])
        if size < 1:
            raise ValueError("`demos` must hold at least one transition, got none.")
        self.demos = ReplayBuffer(size, observation_space, action_space, device=device, n_envs=1,
                                  handle_timeout_termination=False)
        for j in range(size):
            self.demos.add(demos["obs"][j][None], demos["next_obs"][j][None],
                           demos["actions"][j][None], demos["rewards"][j:j + 1],
                           demos["dones"][j:j + 1], [{}])

    def demo_count(self, batch_size: int) -> int:
        """Demonstrations in a batch of ``batch_size``: round(fraction · size)."""
        return int(round(self.demo_fraction * batch_size))

    def sample(self, batch_size: int, env=None) -> ReplayBufferSamples:
        """A batch: ``demo_count(batch_size)`` demonstrations, then online transitions."""
        k = self.demo_count(batch_size)
        parts = []
        if batch_size - k > 0:
            parts.append(super().sample(batch_size - k, env=env))
        if k > 0:
            parts.append(self.demos.sample(k, env=env))
        if len(parts) == 1:
            return parts[0]
        fields = {}
        for name in ReplayBufferSamples._fields:
            vals = [getattr(p, name) for p in parts]
            fields[name] = None if any(x is None for x in vals) else th.cat(vals, dim=0)
        return ReplayBufferSamples(**fields)
