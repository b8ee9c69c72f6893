# rlpd-ogy: the keys of our trainer that are not rl-zoo3's, keyed by env id as rlpd-ogy.yml
# is (agents.learning.zoo.load_hyperparams merges them). backend sb3: the mixed replay
# buffer is SB3's extension point (SBX has none). rlpd: the demonstrations
# (agents.teaching.rlpd: demo_episodes, demo_fraction, teacher_kwargs).
gear_env/Fixed-train-small-v1: &train
  backend: sb3
  eval_freq: 50000
  save_freq: 25000
  rlpd:
    demo_episodes: 16
    demo_fraction: 0.5
gear_env/Windows-train-small-v1: *train
gear_env/Sensing-train-small-v1: *train
gear_env/Damping-train-small-v1: *train
