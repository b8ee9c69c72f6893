# ppo-band: the keys of our trainer that are not rl-zoo3's (see ppo.train.yml), keyed by env
# id as ppo-band.yml is; load_hyperparams merges them into its entries.
#   eval_freq, save_freq: EvalCallback / CheckpointCallback periods in env-steps
#   authority: the authority curriculum (agents.learning.authority): the train env's band is
#     task band x start_factor^(1 - progress / narrow_share) until narrow_share of the
#     budget, then the task's band (v1 Fixed: 5 % -> 1 % detuning; Damping: 2.5 % -> 0.5 %)
gear_env/HelicalGear-v0: &train
  eval_freq: 100000
  save_freq: 100000
  authority:
    start_factor: 5.0
    narrow_share: 0.6
gear_env/Fixed-train-small-v1: *train
gear_env/Windows-train-small-v1: *train
gear_env/Sensing-train-small-v1: *train
gear_env/Damping-train-small-v1: *train
