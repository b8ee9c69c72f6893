# ppo-band-lyap: the privileged reference of ppo-band (issue 27's diagnosis, cell "ppo +
# curriculum"): ppo.yml's entry (reward="lyapunov", a twin of the true state: privileged,
# record {"training_reads": ["twin-reward"], ...}) with ppo-band's authority curriculum
# (ppo-band-lyap.train.yml's `authority`; agents.learning.authority). It says whether the
# curriculum carries a policy that learns at the wide band (the scout: ppo.yml at the 5 %
# band, 1.00 on Fixed-test-small-v1) down to the task's band; it is no from-scratch agent.
# rl-zoo3 reads this file as ppo.yml's entry, without the curriculum.
gear_env/HelicalGear-v0: &gear
  n_envs: 256
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  normalize: "dict(norm_obs=True, norm_reward=True)"
  n_steps: 16
  batch_size: 1024
  n_epochs: 4
  gamma: 0.95
  gae_lambda: 0.9
  learning_rate: !!float 1e-3
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  # ReLU: torch's tanh was ~1/3 of the update's time on this CPU.
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-1.0, activation_fn=nn.ReLU)"
  # Training reward: the env's, minus 4 x the local Lyapunov rate of a twin trajectory,
  # with the effort weighted 0.3 (the dispersion reward alone hardly separates regular
  # from chaotic motion at variance 0.00522). It is the env's own reward="lyapunov",
  # computed inside the native vector env's step (tests/test_agents_rewards.py pins it
  # equal to the Python wrapper agents.learning.rewards.LyapunovReward with these weights, which
  # was ~2x slower per step). Tuned for PPO at the default case.
  env_kwargs:
    reward: lyapunov
    lyapunov_weight: 4.0
    effort_weight: 0.3

# Suite v1 (small authority): the same entry again.
gear_env/Fixed-train-small-v1: *gear
gear_env/Windows-train-small-v1: *gear
gear_env/Sensing-train-small-v1: *gear
gear_env/Damping-train-small-v1: *gear
