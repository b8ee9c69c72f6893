# sac-obs-economy: sac-obs (SAC from scratch on the env's observation-only reward) with the
# adaptive effort weight of sac-obs-economy.train.yml (issue 27's economy: hold the orbit
# at the least actuator effort), in rl-baselines3-zoo's format (see sac.yml):
#   python train.py --algo sac-obs-economy --env gear_env/Damping-train-small-v1 --out runs/econ
# Reward: reward="return", record {"training_reads": "observation", "teacher": null,
# "hybrid": false}. The entry is sac-obs.yml's but for the budget: the weight adapts from
# 25 % to 75 % of it, and the budget leaves that window room to reach Damping's weight.
gear_env/HelicalGear-v0: &gear
  n_envs: 64
  n_timesteps: !!float 8e5
  policy: 'MlpPolicy'
  normalize: "dict(norm_obs=True, norm_reward=False)"
  learning_rate: !!float 1e-3
  buffer_size: 200000
  batch_size: 256
  learning_starts: 2048
  gamma: 0.99
  tau: 0.02
  train_freq: 1
  gradient_steps: 16
  ent_coef: 0.005
  policy_kwargs: "dict(net_arch=[64, 64])"
  env_kwargs:
    reward: return

gear_env/Fixed-train-small-v1: *gear
gear_env/Windows-train-small-v1: *gear
gear_env/Sensing-train-small-v1: *gear
gear_env/Damping-train-small-v1: *gear
