# rlpd-ogy: SAC whose every batch is half ogy-delay demonstrations (RLPD's symmetric
# sampling, Ball et al. 2023; agents.teaching.rlpd), keyed by env id like ppo.yml:
#   python train.py --algo rlpd-ogy --env gear_env/Fixed-train-small-v1 --out runs/rlpd-ogy
# The SAC entry of sac.yml (SB3: the mixed replay buffer is SB3's extension point, so no
# SBX backend), trained on reward="return", the env's observation-only period-p return
# residual: {"training_reads": "observation", "teacher": "ogy-delay"}.
gear_env/Fixed-train-small-v1: &gear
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
  env_kwargs:
    reward: return
gear_env/Windows-train-small-v1: *gear
gear_env/Sensing-train-small-v1: *gear
gear_env/Damping-train-small-v1: *gear
