# PPO for gear_env/HelicalGear-v0, in rl-baselines3-zoo's format (only keys rl-zoo3 knows;
# our trainer's own keys are in ppo.train.yml; tests/test_rl_zoo.py runs every shipped yml):
#   python train.py --algo ppo --env gear_env/HelicalGear-v0 --out runs/ppo
#   python -m rl_zoo3.train --algo ppo --env gear_env/HelicalGear-v0 --gym-packages gear_env \
#       -conf agents/learning/hyperparams/ppo.yml
# Massively parallel PPO (Rudin et al. 2021): many envs in one native vector env, short
# rollouts, few epochs of large minibatches. n_timesteps is the suite's standard budget
# (1M env-steps). Throughput: benchmarks/bench_training.py measures this entry against
# the one before it (16 envs, 128-step rollouts, 10 epochs of 256, tanh, the Python
# reward wrapper) in the same run: 6.7x and 8.1x faster in two runs at load 14-18 on
# 2 cores, 7.2x (30,900 env-steps/s) at load ~1, and 6.8x (40,300 env-steps/s, the old
# entry 5,950) at load 0.6 after the step core's SIMD fix; 2 torch threads instead of 1:
# +2-3 %. Learning: 1.0, 0.8, 0.8 closed-loop regular at 102,400 steps and 0.9, 0.9,
# 1.0 at 200,704 (3 seeds) on the noise-free chaotic window of
# tests/test_agents_training.py, where the old entry scored 0.9 once (24,576 steps).
gear_env/HelicalGear-v0: &gear
  n_envs: 256
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  normalize: "dict(norm_obs=True, norm_reward=True)"
  n_steps: 16
  batch_size: 1024
  n_epochs: 4
  gamma: 0.95
  gae_lambda: 0.9
  learning_rate: !!float 1e-3
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  # ReLU: torch's tanh was ~1/3 of the update's time on this CPU.
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-1.0, activation_fn=nn.ReLU)"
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
