# td3-obs: TD3 trained from scratch on the env's observation-only reward (issue 27 item 4),
# in rl-baselines3-zoo's format (see td3.yml):
#   python train.py --algo td3-obs --env gear_env/Fixed-train-small-v1 --out runs/td3-obs
# Reward: reward="return", record {"training_reads": "observation", "teacher": null,
# "hybrid": false}. Against td3.yml: Gaussian action noise 0.05 (a twentieth of the band
# instead of a tenth), gamma 0.99, and td3.yml's 4 envs raised to sac.yml's 64 with 16
# gradient steps per vector step (the same 1 : 4 ratio of updates to transitions).
# Backend: td3-obs.train.yml (SBX where installed, else SB3).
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
  train_freq: 1
  gradient_steps: 16
  noise_type: 'normal'
  noise_std: 0.05
  policy_kwargs: "dict(net_arch=[64, 64])"
  env_kwargs:
    reward: return

gear_env/Fixed-train-small-v1: *gear
gear_env/Windows-train-small-v1: *gear
gear_env/Sensing-train-small-v1: *gear
gear_env/Damping-train-small-v1: *gear
