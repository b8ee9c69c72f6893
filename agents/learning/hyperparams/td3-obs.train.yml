# td3-obs: the keys of our trainer that are not rl-zoo3's (see ppo.train.yml), keyed by env
# id as td3-obs.yml is; load_hyperparams merges them into its entries.
#   eval_freq, save_freq: EvalCallback / CheckpointCallback periods in env-steps
#   backend: sbx trains with SBX's TD3 (JAX, the extra gear-env[sbx]), as sac.train.yml
#     does; without the extra it falls back to SB3 with a warning. config.yml records
#     the backend a run used.
gear_env/HelicalGear-v0: &train
  backend: sbx
  eval_freq: 50000
  save_freq: 25000
gear_env/Fixed-train-small-v1: *train
gear_env/Windows-train-small-v1: *train
gear_env/Sensing-train-small-v1: *train
gear_env/Damping-train-small-v1: *train
