"""Teachers and their demonstrations, for the imitation and RLPD agents (issue 27, item 4).

- :func:`make_teacher_venv`: the Python vector env (SB3's ``DummyVecEnv`` over single
  gear envs, optionally ``VecFrameStack``) on which a teacher acts, so that a privileged
  teacher can read each sub-env's true state;
- :class:`TeacherPolicy`: a classical controller of ``agents.controllers`` as an SB3
  ``BasePolicy`` (what ``imitation``'s DAgger takes as its expert). It keeps one
  controller per sub-env, reset at each episode start, and feeds controller i the
  observation stream of sub-env i (the newest frame of a stacked observation): a
  stateful observation-only teacher such as ``ogy-delay`` (its delay line of applied
  actions) then sees exactly what it would see running the episode itself, also in
  DAgger's rollouts where the student's actions drive the env. ``lqr`` instead reads
  its sub-env's true 14-state (privileged: the student never does);
- :func:`collect_demos`: transitions of a teacher (obs, next_obs, action, reward, done)
  for a replay buffer;
  for a replay buffer (``agents.learning.buffers.DemoMixReplayBuffer``).

This layer sits above ``agents.controllers`` and ``agents.learning``: it is where a
controller meets a learner.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecFrameStack

from agents.controllers import PRIVILEGED_NAMES, EnvInfo, make_controller
from agents.envs import make_env
from gear_env import _validate as v

#: Env keywords of a training reward: the teacher's learning phase (ogy-delay's) runs
#: the train split without them, as the benchmark's ogy-delay reference does.
REWARD_KEYS = ("reward", "lyapunov_weight", "effort_weight")


def make_teacher_venv(env_id: str, env_kwargs: Mapping[str, Any], n_envs: int, seed: int,
                      *, frame_stack: int = 1) -> VecEnv:
    """``DummyVecEnv`` of ``n_envs`` gear envs (sub-env i seeded ``seed + i``), stacked.

    Args:
        env_id: The train split.
        env_kwargs: Its keywords (the run's merged ``env_kwargs``).
        n_envs: Sub-envs.
        seed: First seed.
        frame_stack: k > 1 wraps SB3's ``VecFrameStack(n_stack=k)``: the student sees
            the last k observations, oldest first, zeros before the episode's first
            (``agents.evaluate.SB3Agent`` stacks the same way at deployment).
    """
    n_envs = v.integer_at_least("n_envs", n_envs, 1)
    frame_stack = v.integer_at_least("frame_stack", frame_stack, 1)
    venv = DummyVecEnv([lambda: make_env(env_id, dict(env_kwargs)) for _ in range(n_envs)])
    venv.seed(seed)
    return VecFrameStack(venv, frame_stack) if frame_stack > 1 else venv


def base_envs(venv: VecEnv) -> list:
    """The single gym envs under a (stacked) ``DummyVecEnv``."""
    while not isinstance(venv, DummyVecEnv):
        venv = venv.venv
    return list(venv.envs)


class TeacherPolicy(BasePolicy):
    """A classical controller as an SB3 policy over a vector env (DAgger's expert).

    Args:
        venv: The env from :func:`make_teacher_venv` (its spaces are the policy's).
        make: ``make(env) -> controller`` for each single sub-env (a privileged teacher
            binds to that env's state).
        name: The controller's name (for ``describe``).
    """

    def __init__(self, venv: VecEnv, make: Callable[[Any], Any], name: str):
        super().__init__(venv.observation_space, venv.action_space)
        self.teacher_name = name
        self.controllers = [make(env) for env in base_envs(venv)]
        self.frame = int(base_envs(venv)[0].observation_space.shape[0])
        self._started = np.zeros(len(self.controllers), dtype=bool)

    def _predict(self, observation, deterministic: bool = False):  # pragma: no cover
        raise NotImplementedError("TeacherPolicy acts through predict (numpy, per sub-env).")

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        """Actions of every sub-env's controller on its newest observation frame."""
        obs = np.asarray(observation, dtype=np.float64)
        obs = obs.reshape(len(self.controllers), -1)[:, -self.frame:]
        starts = (np.zeros(len(obs), dtype=bool) if episode_start is None
                  else np.asarray(episode_start, dtype=bool).reshape(-1))
        acts = []
        for i, ctrl in enumerate(self.controllers):
            if starts[i] or not self._started[i]:
                ctrl.reset()
                self._started[i] = True
            acts.append(ctrl.predict(obs[i])[0])
        return np.asarray(acts, dtype=np.float32), None

    def reset_episodes(self) -> None:
        """Reset every controller at the next call (a new rollout begins)."""
        self._started[:] = False


def make_teacher(name: str, venv: VecEnv, *, env_id: str, env_kwargs: Mapping[str, Any],
                 options: Mapping[str, Any] | None = None) -> TeacherPolicy:
    """The teacher ``name`` (``ogy-delay`` or ``lqr``) over ``venv``'s sub-envs.

    ``ogy-delay`` is identified on the train split ``env_id`` (its reward keywords
    removed) and copied per sub-env (``for_twin``: one shared design); ``lqr`` binds to
    each sub-env's true state.
    """
    options = dict(options or {})
    envs = base_envs(venv)
    info = EnvInfo.from_env(envs[0])
    if name == "ogy-delay":
        split = {k: x for k, x in env_kwargs.items() if k not in REWARD_KEYS}
        proto = make_controller(name, info, train_env_id=env_id, train_env_kwargs=split,
                                **options)
        return TeacherPolicy(venv, lambda env: proto.for_twin(env), name)
    if name in PRIVILEGED_NAMES:
        return TeacherPolicy(venv, lambda env: make_controller(name, info, env=env, **options),
                             name)
    raise ValueError(f"`teacher` must be 'ogy-delay' or one of {', '.join(PRIVILEGED_NAMES)}, "
                     f"got {name!r}.")


def collect_demos(teacher: TeacherPolicy, venv: VecEnv, *, episodes: int) -> dict[str, np.ndarray]:
    """Run ``teacher`` on ``venv`` for ``episodes`` whole episodes; its transitions.

    Returns:
        ``{"obs", "next_obs", "actions", "rewards", "dones"}``, one row per transition;
        ``next_obs`` of an episode's last step is its terminal observation and ``dones``
        is the env's termination (a time limit is not one, as SB3's replay buffer's
        ``handle_timeout_termination`` treats it).
    """
    episodes = v.integer_at_least("episodes", episodes, 1)
    n = venv.num_envs
    rows: dict[str, list] = {k: [] for k in ("obs", "next_obs", "actions", "rewards", "dones")}
    teacher.reset_episodes()
    obs = venv.reset()
    starts = np.ones(n, dtype=bool)
    finished = np.zeros(n, dtype=int)
    per_env = -(-episodes // n)  # whole rounds: every sub-env runs as many episodes
    while finished.min() < per_env:
        act, _ = teacher.predict(obs, episode_start=starts)
        nxt, rew, done, infos = venv.step(act)
        for i in range(n):
            if finished[i] >= per_env:
                continue
            final = infos[i].get("terminal_observation") if done[i] else None
            rows["obs"].append(obs[i])
            rows["next_obs"].append(nxt[i] if final is None else final)
            rows["actions"].append(act[i])
            rows["rewards"].append(rew[i])
            rows["dones"].append(bool(done[i]) and not infos[i].get("TimeLimit.truncated", False))
            finished[i] += int(done[i])
        obs, starts = nxt, done
    return {k: np.asarray(x, dtype=np.float32) for k, x in rows.items()}
