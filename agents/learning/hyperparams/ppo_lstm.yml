# RecurrentPPO (sb3-contrib, the extra gear-env[recurrent]) for gear_env/HelicalGear-v0,
# in rl-baselines3-zoo's format (its name there is ppo_lstm too):
#   python train.py --algo ppo_lstm --env gear_env/Sensing-train-small-v1 --out runs/lstm
#   python -m rl_zoo3.train --algo ppo_lstm --env gear_env/Sensing-train-small-v1 --gym-packages \
#       gear_env -conf agents/learning/hyperparams/ppo_lstm.yml
# An LSTM policy (and critic) for the partially observed tasks: under Sensing the agent
# sees a window of noisy x13 readings through a rate-limited actuator, under Plant the
# plant's parameters are hidden, and a memory can estimate what one observation cannot.
# ppo.yml's entry otherwise (gamma, GAE, learning rate, clip, 4 epochs, ReLU, the Lyapunov
# shaping, the 1M-step budget), with an LSTM of 64 units before a 64-unit layer in the
# actor and (its own LSTM) the critic. 128 envs x 32-step rollouts: gradients flow through
# 32 steps (32 mesh periods) of memory, the LSTM state itself is carried across rollouts.
# Two minibatches of 2048: in a minibatch that holds an episode start sb3-contrib steps
# the LSTM one time step at a time, a cost that grows with the number of minibatches, not
# their size (64 envs x 64 steps in minibatches of 1024 ran 100-680 env-steps/s here).
# Throughput, learn() wall time on gear_env/Sensing-train-small-v1, 2 cores shared with a
# running benchmark (load 4.0-4.3 by uptime): 3,200 env-steps/s over 49,152 steps, PPO's
# entry 3,430 in the same conditions just before; 3,000-5,400 over 20,480 steps (4 runs).
# At the full budget in a benchmark job (one numba and one torch thread, load 1-2):
# 1,003,520 steps in 110-132 s of training, 7,600-9,100 env-steps/s (5 seeds on
# Sensing-train-small-v1, docs/results/recurrent/timing.json).
# Without the critic's LSTM (enable_critic_lstm=False) it measured ~2x faster.
gear_env/HelicalGear-v0: &gear
  n_envs: 128
  n_timesteps: !!float 1e6
  policy: 'MlpLstmPolicy'
  normalize: "dict(norm_obs=True, norm_reward=True)"
  n_steps: 32
  batch_size: 2048
  n_epochs: 4
  gamma: 0.95
  gae_lambda: 0.9
  learning_rate: !!float 1e-3
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs: "dict(lstm_hidden_size=64, net_arch=[64], log_std_init=-1.0, activation_fn=nn.ReLU, ortho_init=False)"
  # Training reward: the env's own reward="lyapunov" with ppo.yml's weights (see there).
  env_kwargs:
    reward: lyapunov
    lyapunov_weight: 4.0
    effort_weight: 0.3

# The task suite's train splits (gear_env.suite) train with the same entry.
gear_env/Fixed-train-v0: *gear
gear_env/Windows-train-v0: *gear
gear_env/RunUp-train-v0: *gear
gear_env/Plant-train-v0: *gear
gear_env/Sensing-train-v0: *gear
gear_env/Damping-train-v0: *gear
# Suite v1 (small authority): the same entry again.
gear_env/Fixed-train-small-v1: *gear
gear_env/Windows-train-small-v1: *gear
gear_env/Sensing-train-small-v1: *gear
gear_env/Damping-train-small-v1: *gear
