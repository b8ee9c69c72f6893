# bc-ogy: behaviour cloning of ogy-delay (observation-only teacher) with the `imitation`
# library (agents.teaching.imitation), in rl-baselines3-zoo's layout keyed by env id:
#   python train.py --algo bc-ogy --env gear_env/Fixed-train-small-v1 --out runs/bc-ogy
# n_timesteps: env-steps of teacher demonstrations (32 episodes of 256 steps). The student
# is PPO's MlpPolicy (saved as a PPO model.zip, so PPO can fine-tune it); the env's reward
# is never read, so what it read in training is the teacher's observations and actions:
# {"training_reads": "observation", "teacher": "ogy-delay"} (agents.learning.learned).
gear_env/Fixed-train-small-v1: &gear
  n_envs: 8
  n_timesteps: 8192
  policy: 'MlpPolicy'
  policy_kwargs: "dict(net_arch=[64, 64], activation_fn=nn.ReLU)"
gear_env/Windows-train-small-v1: *gear
gear_env/Sensing-train-small-v1: *gear
gear_env/Damping-train-small-v1: *gear
