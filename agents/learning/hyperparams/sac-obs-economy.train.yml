# sac-obs-economy: the keys of our trainer that are not rl-zoo3's (see ppo.train.yml), keyed
# by env id as sac-obs-economy.yml is; load_hyperparams merges them into its entries.
#   effort_adapt: the effort weight starts at the env's own (0.01); from 25 % to 75 % of
#     the budget it rises while the agent's own return residual (the reward without its
#     effort term, over the last two episodes) stays within `slack` of its best, and
#     falls back beyond (agents.learning.effort.EffortAdapt). One setting for both
#     control modes: the effort ramp's end differs between them (0.07 on Fixed, 0.3 on
#     Damping; docs/results/from-scratch.md).
#   backend: sbx, as sac-obs.train.yml; eval_freq, save_freq as there.
gear_env/HelicalGear-v0: &train
  backend: sbx
  eval_freq: 50000
  save_freq: 25000
  effort_adapt: {slack: 0.1, rate: 1.5, begin: 0.25, until: 0.75, window: 512}
gear_env/Fixed-train-small-v1: *train
gear_env/Windows-train-small-v1: *train
gear_env/Sensing-train-small-v1: *train
gear_env/Damping-train-small-v1: *train
