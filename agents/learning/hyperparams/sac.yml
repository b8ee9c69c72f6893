# SAC for gear_env/HelicalGear-v0, in rl-baselines3-zoo's format (see ppo.yml).
# n_timesteps is the suite's standard budget (200k env-steps). 64 envs in one native
# vector env with 16 gradient steps per vector step keep the previous entry's ratio of
# one gradient step per 4 transitions (4 envs, 1 gradient step) at far fewer Python
# round trips; sac.train.yml's backend: sbx trains with SBX (JAX; the extra gear-env[sbx]) and falls
# back to SB3 with a warning where it is not installed. benchmarks/bench_training.py
# measures SB3 and SBX with this entry against the previous one in the same run.
gear_env/HelicalGear-v0: &gear
  n_envs: 64
  n_timesteps: !!float 2e5
  policy: 'MlpPolicy'
  normalize: "dict(norm_obs=True, norm_reward=False)"
  learning_rate: !!float 1e-3
  buffer_size: 200000
  batch_size: 256
  learning_starts: 2048
  gamma: 0.95
  tau: 0.02
  train_freq: 1
  gradient_steps: 16
  ent_coef: 'auto'
  policy_kwargs: "dict(net_arch=[64, 64])"
  # Training reward: the env's, minus 4 x the local Lyapunov rate of a twin trajectory,
  # with the effort weighted 0.3 (the dispersion reward alone hardly separates regular
  # from chaotic motion at variance 0.00522). It is the env's own reward="lyapunov",
  # computed inside the native vector env's step (tests/test_agents_rewards.py pins it
  # equal to the Python wrapper agents.learning.rewards.LyapunovReward with these weights, which
  # was ~2x slower per step). Tuned for PPO at the default case.
  env_kwargs:
    reward: lyapunov
    lyapunov_weight: 4.0
    effort_weight: 0.3

# The task suite's train splits (gear_env.suite) train with the same entry: one set of
# hyperparameters across the benchmark, as rliable-style comparisons assume.
gear_env/Fixed-train-v0: *gear
gear_env/Windows-train-v0: *gear
gear_env/RunUp-train-v0: *gear
gear_env/Plant-train-v0: *gear
gear_env/Sensing-train-v0: *gear
gear_env/Damping-train-v0: *gear
# Suite v1 (small authority): the same entry again.
gear_env/Fixed-train-small-v1: *gear
gear_env/Windows-train-small-v1: *gear
gear_env/Sensing-train-small-v1: *gear
gear_env/Damping-train-small-v1: *gear
