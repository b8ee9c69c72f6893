# ogy-delay+ppo: residual PPO on top of ogy-delay (agents.hybrid.residual), in
# rl-baselines3-zoo's format (see ppo.yml):
#   python train.py --algo ogy-delay+ppo --env gear_env/Fixed-train-small-v1 --out runs/res
# The env acts on clip(a_ogy-delay + bound * a_policy, -1, 1): the wrapper below runs
# ogy-delay (observation only, tuned on the same train split) on the raw observation
# stream; `bound` 0.25 is the residual's share of the band. ResidualActorCriticPolicy
# zeroes the action mean, so the untrained agent is ogy-delay exactly; log_std_init -2
# (sigma 0.135 of the residual, 0.034 action units) explores inside the bound.
# Reward: the env's observation-only reward="return" (issue 27 item 3), so the record is
# {"training_reads": "observation", "teacher": null, "hybrid": "ogy-delay"}.
# PPO's settings are ppo.yml's except gamma 0.99 (issue 27: the reward reacts late).

gear_env/HelicalGear-v0:
  n_envs: 256
  n_timesteps: !!float 1e6
  policy: 'agents.hybrid.residual.ResidualActorCriticPolicy'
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
  env_kwargs:
    reward: return
  vec_env_wrapper:
    - agents.hybrid.residual.ResidualVecEnv:
        train_env_id: gear_env/HelicalGear-v0
        bound: 0.25

gear_env/Fixed-train-small-v1:
  n_envs: 256
  n_timesteps: !!float 1e6
  policy: 'agents.hybrid.residual.ResidualActorCriticPolicy'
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
  env_kwargs:
    reward: return
  vec_env_wrapper:
    - agents.hybrid.residual.ResidualVecEnv:
        train_env_id: gear_env/Fixed-train-small-v1
        bound: 0.25

gear_env/Windows-train-small-v1:
  n_envs: 256
  n_timesteps: !!float 1e6
  policy: 'agents.hybrid.residual.ResidualActorCriticPolicy'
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
  env_kwargs:
    reward: return
  vec_env_wrapper:
    - agents.hybrid.residual.ResidualVecEnv:
        train_env_id: gear_env/Windows-train-small-v1
        bound: 0.25

gear_env/Sensing-train-small-v1:
  n_envs: 256
  n_timesteps: !!float 1e6
  policy: 'agents.hybrid.residual.ResidualActorCriticPolicy'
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
  env_kwargs:
    reward: return
  vec_env_wrapper:
    - agents.hybrid.residual.ResidualVecEnv:
        train_env_id: gear_env/Sensing-train-small-v1
        bound: 0.25

gear_env/Damping-train-small-v1:
  n_envs: 256
  n_timesteps: !!float 1e6
  policy: 'agents.hybrid.residual.ResidualActorCriticPolicy'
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
  env_kwargs:
    reward: return
  vec_env_wrapper:
    - agents.hybrid.residual.ResidualVecEnv:
        train_env_id: gear_env/Damping-train-small-v1
        bound: 0.25
