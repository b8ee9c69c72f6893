# dagger-ogy: DAgger (Ross et al. 2011) of ogy-delay with the `imitation` library
# (agents.teaching.imitation), keyed by env id like ppo.yml:
#   python train.py --algo dagger-ogy --env gear_env/Fixed-train-small-v1 --out runs/dagger-ogy
# n_timesteps: env-steps of DAgger rollouts in rounds of round_steps; the first round is
# the teacher's alone (beta = 1, i.e. BC), beta then falls linearly to 0 over
# rampdown_rounds rounds; after each round the student is refitted on every label so far.
# The teacher, stateful, is fed the observation stream of the rollout (agents.teaching.demos).
gear_env/Fixed-train-small-v1: &gear
  n_envs: 8
  n_timesteps: 16384
  policy: 'MlpPolicy'
  policy_kwargs: "dict(net_arch=[64, 64], activation_fn=nn.ReLU)"
gear_env/Windows-train-small-v1: *gear
gear_env/Sensing-train-small-v1: *gear
gear_env/Damping-train-small-v1: *gear
