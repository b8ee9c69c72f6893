# sac-obs: SAC trained from scratch on the env's observation-only reward (issue 27 item 4),
# in rl-baselines3-zoo's format (see sac.yml):
#   python train.py --algo sac-obs --env gear_env/Fixed-train-small-v1 --out runs/sac-obs
# Reward: reward="return", record {"training_reads": "observation", "teacher": null,
# "hybrid": false}. Against sac.yml: a small fixed entropy coefficient (0.005) instead of
# 'auto' (issue 27: SAC's automatic entropy keeps its noise as wide as the band), gamma
# 0.99. Backend: sac-obs.train.yml (SBX where installed, else SB3).
gear_env/HelicalGear-v0: &gear
  n_envs: 64
  n_timesteps: !!float 2e5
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
