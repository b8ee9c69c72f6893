# ppo-orbit: the keys of our trainer that are not rl-zoo3's (see ppo.train.yml), keyed by env
# id as ppo-orbit.yml is; load_hyperparams merges them into its entries.
#   eval_freq, save_freq: EvalCallback / CheckpointCallback periods in env-steps
gear_env/HelicalGear-v0: &train
  eval_freq: 100000
  save_freq: 100000
gear_env/Fixed-train-small-v1: *train
gear_env/Windows-train-small-v1: *train
gear_env/Sensing-train-small-v1: *train
gear_env/Damping-train-small-v1: *train
