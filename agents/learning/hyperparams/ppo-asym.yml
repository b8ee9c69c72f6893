# ppo-asym: asymmetric actor-critic PPO (Pinto et al. 2018; agents.learning.asymmetric),
# in rl-baselines3-zoo's format (see ppo.yml):
#   python train.py --algo ppo-asym --env gear_env/Fixed-train-small-v1 --out runs/asym
# In training the observation is Dict(obs, state): the wrapper adds the env's true
# 14-state, which only the critic reads (AsymmetricActorCriticPolicy: the actor's
# features extractor reads "obs" alone). Deployed, the actor reads the observation only.
# Record: {"training_reads": ["state-critic"], "teacher": null, "hybrid": false}.
# Reward: the env's observation-only reward="return", so the critic's input is the only
# privilege. PPO's settings are ppo.yml's except gamma 0.99 and log_std_init -2 (issue 27:
# exploration as wide as the band, a reward that reacts late).
gear_env/HelicalGear-v0: &gear
  n_envs: 256
  n_timesteps: !!float 1e6
  policy: 'agents.learning.asymmetric.AsymmetricActorCriticPolicy'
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
  vec_env_wrapper: agents.learning.asymmetric.StateObservationVecEnv
  env_kwargs:
    reward: return

# Suite v1 (small authority): the same entry.
gear_env/Fixed-train-small-v1: *gear
gear_env/Windows-train-small-v1: *gear
gear_env/Sensing-train-small-v1: *gear
gear_env/Damping-train-small-v1: *gear
