# ppo-obs: PPO trained from scratch on the env's observation-only reward (issue 27 item 4),
# in rl-baselines3-zoo's format (see ppo.yml):
#   python train.py --algo ppo-obs --env gear_env/Fixed-train-small-v1 --out runs/ppo-obs
# Reward: reward="return" (the period-p return residual of the observed Poincaré points),
# so the record is {"training_reads": "observation", "teacher": null, "hybrid": false}.
# Against ppo.yml (reward="lyapunov", privileged): the exploration is small (log_std_init
# -3: sigma 0.05 of the band, issue 27's first suspect) and gamma 0.99 (the return
# residual reacts a few periods after the kick). The diagnosis scout of helper `learn`
# had not published its table when this entry was written; its first cells (300k steps,
# 1 seed, Fixed) measured reward="return" with log_std_init -1 at 0.0 regular.
gear_env/HelicalGear-v0: &gear
  n_envs: 256
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  normalize: "dict(norm_obs=True, norm_reward=True)"
  n_steps: 16
  batch_size: 1024
  n_epochs: 4
  gamma: 0.99
  gae_lambda: 0.9
  learning_rate: !!float 1e-3
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-3.0, activation_fn=nn.ReLU)"
  env_kwargs:
    reward: return

# Suite v1 (small authority): the same entry.
gear_env/Fixed-train-small-v1: *gear
gear_env/Windows-train-small-v1: *gear
gear_env/Sensing-train-small-v1: *gear
gear_env/Damping-train-small-v1: *gear
