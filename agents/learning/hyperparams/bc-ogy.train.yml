# bc-ogy: the keys of our trainer that are not rl-zoo3's, keyed by env id as bc-ogy.yml is
# (agents.learning.zoo.load_hyperparams merges them): the imitation settings of
# agents.teaching.imitation (bc_epochs, batch_size, learning_rate, round_steps,
# rampdown_rounds, frame_stack, teacher_kwargs).
gear_env/Fixed-train-small-v1: &train
  imitation:
    bc_epochs: 20
    batch_size: 256
    learning_rate: !!float 1e-3
gear_env/Windows-train-small-v1: *train
gear_env/Sensing-train-small-v1: *train
gear_env/Damping-train-small-v1: *train
