# ppo: the keys of our trainer (agents.learning.training.train, train.py) that are not
# rl-zoo3's, keyed by env id as ppo.yml is. load_hyperparams merges this entry into
# ppo.yml's, so our runs see both; rl_zoo3 reads ppo.yml alone (its ExperimentManager
# passes every key it does not know to the algorithm's constructor, which rejects these).
#   eval_freq, save_freq: EvalCallback / CheckpointCallback periods in env-steps
#   backend: "sb3" (default) or "sbx" (JAX, the extra gear-env[sbx]; SB3 if missing)
# Rare enough not to slow training, often enough for agents.benchmark.curves' log-spaced
# checkpoints.
gear_env/HelicalGear-v0: &train
  eval_freq: 100000
  save_freq: 100000
gear_env/Fixed-train-v0: *train
gear_env/Windows-train-v0: *train
gear_env/RunUp-train-v0: *train
gear_env/Plant-train-v0: *train
gear_env/Sensing-train-v0: *train
gear_env/Damping-train-v0: *train
gear_env/Fixed-train-small-v1: *train
gear_env/Windows-train-small-v1: *train
gear_env/Sensing-train-small-v1: *train
gear_env/Damping-train-small-v1: *train
