# dagger-lqr: teacher-student distillation of lqr (periodic LQR on the model and the true
# 14-state: a privileged teacher) into an observation-only student by DAgger
# (agents.teaching.imitation), keyed by env id like ppo.yml:
#   python train.py --algo dagger-lqr --env gear_env/Sensing-train-small-v1 --out runs/dagger-lqr
# Memory: the student reads the last frame_stack observations (SB3's VecFrameStack in
# training, agents.evaluate.SB3Agent at deployment), for the partially observed Sensing
# split (a noisy x13 only). At deployment it reads only the observation; in training its
# labels came from the true state: {"training_reads": ["lqr-teacher"], "teacher": "lqr"}.
gear_env/Fixed-train-small-v1: &gear
  n_envs: 8
  n_timesteps: 16384
  policy: 'MlpPolicy'
  policy_kwargs: "dict(net_arch=[128, 128], activation_fn=nn.ReLU)"
gear_env/Windows-train-small-v1: *gear
gear_env/Sensing-train-small-v1: *gear
gear_env/Damping-train-small-v1: *gear
