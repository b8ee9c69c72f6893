"""Training SB3 agents: ``train`` (the whole of ``train.py``), the rewards, the zoo ymls.

- :mod:`agents.learning.training`: ``train(algo, ...)``, the algorithm classes, the
  hyperparameters of ``hyperparams/<algo>.yml`` (rl-zoo3 entries keyed by env id) and
  ``hyperparams/<algo>.train.yml`` (our trainer's own keys);
- :mod:`agents.learning.rewards`: the reward wrappers (``LyapunovReward``) and ``INFO_KEYS``.

It imports ``agents.envs`` and ``gear_env`` only (never a controller or the benchmark).
"""
