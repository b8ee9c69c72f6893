# ppo-band: ppo-obs with an authority curriculum (issue 27 item 4; agents.learning.authority),
# in rl-baselines3-zoo's format (see ppo.yml):
#   python train.py --algo ppo-band --env gear_env/Fixed-train-small-v1 --out runs/ppo-band
# The train env's band (max_detuning for frequency control, max_damping for damping)
# starts at 5x the task's and narrows geometrically to the task's over the first 60 % of
# the budget, then stays there (the schedule is ppo-band.train.yml's `authority`, a key of
# our trainer: rl-zoo3 reads this file as the plain ppo-obs entry, without the curriculum).
# The action stays a in [-1, 1] of the current band; at the end the train env is the task's
# env, and the model is deployed at the task's band (config.yml's env_kwargs are the task's).
# Everything else is ppo-obs.yml's, so ppo-band vs ppo-obs measures the curriculum alone:
# reward="return" (observation-only), gamma 0.99, log_std_init -3, the env's own resets.
# Record: {"training_reads": "observation", "teacher": null, "hybrid": false}.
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
