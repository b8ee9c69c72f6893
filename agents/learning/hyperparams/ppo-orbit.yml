# ppo-orbit: PPO with a reverse curriculum of start states near the target orbit
# (Florensa et al. 2017; agents.learning.curriculum), in rl-baselines3-zoo's format:
#   python train.py --algo ppo-orbit --env gear_env/Fixed-train-small-v1 --out runs/orbit
# Training episodes start within r of the period-4 orbit (set_state after the env's own
# reset; r from 0.01 to 1.28 half backlashes, one rung out when half of the last 32
# episodes at a rung end within 0.1 of the orbit; a quarter keep the env's start).
# Deployed, it runs from the env's own resets and reads the observation only.
# Record: {"training_reads": ["orbit-resets"], "teacher": null, "hybrid": false}.
# Reward: the env's observation-only reward="return", so the starts are the only
# privilege. PPO's settings are ppo-obs.yml's (gamma 0.99, log_std_init -2 here).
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
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-2.0, activation_fn=nn.ReLU)"
  vec_env_wrapper: agents.learning.curriculum.OrbitStartVecEnv
  env_kwargs:
    reward: return

# Suite v1 (small authority): the same entry.
gear_env/Fixed-train-small-v1: *gear
gear_env/Windows-train-small-v1: *gear
gear_env/Sensing-train-small-v1: *gear
gear_env/Damping-train-small-v1: *gear
