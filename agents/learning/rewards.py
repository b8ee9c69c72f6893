"""Training-time reward shaping: the local Lyapunov rate of a twin trajectory.

The env's reward, −D − effort_weight · effort, scores periodicity with the dispersion
indicator D of the last 32 Poincaré points. Under the default noise (variance 0.00522)
D hardly separates regular from chaotic motion at ω0 = 1.2: over the same 4 held-out
episodes no-control gives mean D = 0.135 (exponent > 0 in every episode) and a constant
detuning a = −0.35 gives D = 0.128 (exponent < 0 in every episode), so an agent trained
on D alone has almost nothing to learn from. ``LyapunovReward`` adds the quantity the
evaluation scores: it carries a twin trajectory ``y = x + d0 e`` beside every
sub-env, advances it with the kernel under the same Ω_k and Δξ as the env (Benettin's
method, renormalised every step), and adds

    r' = r_env − lyapunov_weight · clip(log(|y − x| / d0), −rate_clip, rate_clip)
             − (effort_weight − env_effort_weight) · effort

so that the shaped reward weighs the effort by ``effort_weight`` whatever the env's own
``effort_weight`` is
so the undiscounted shaped return is r_env's minus lyapunov_weight · λ · (elapsed
periods): maximising it minimises the finite-time exponent that ``agents.evaluate``
reports, at the env's effort cost. Only training uses it; every evaluation scores the
env's own reward.

The same shaping is the env option ``reward="lyapunov"`` (computed in the env's step
core, so CleanRL, TorchRL or RLlib get it too; ``tests/test_agents_rewards.py`` checks
that both give the same rewards). Train with it from ``train.py`` with
``--env-kwargs reward=lyapunov``; this wrapper stays for SB3 runs that already use it.

It works over the native adapter (``gear_env.envs.sb3``, info keys
``mesh_frequencies`` and ``delta_xi``) and over SB3's ``DummyVecEnv`` of single envs
(what ``rl_zoo3 train`` builds), since both expose ``state``, ``params`` and
``steps_per_period``.
"""

from __future__ import annotations

import math

import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper

from gear_env import _validate as v
from gear_env import dynamics as dyn

#: Info keys the wrapper needs from the env (pass as ``info_keys`` to the adapter).
INFO_KEYS = ("mesh_frequencies", "delta_xi", "effort")


class LyapunovReward(VecEnvWrapper):
    """Add −(local Lyapunov rate of a twin trajectory) to the reward of a gear VecEnv.

    Args:
        venv: A VecEnv of ``gear_env/HelicalGear-v0``.
        lyapunov_weight: Weight of the rate, per agent step. Default 1.
        effort_weight: Total weight of the env's effort term in the shaped reward; None
            (default) keeps the env's ``effort_weight``.
        rate_clip: Bound of |log(d/d0)| per step (a kernel blow-up cannot dominate the
            return). Default 2.
        d0: Twin separation. Default 1e-8 (as ``gear_env.analysis.lyapunov``).
    """

    def __init__(self, venv, *, lyapunov_weight: float = 1.0, effort_weight: float | None = None,
                 rate_clip: float = 2.0, d0: float = 1e-8):
        super().__init__(venv)
        self.lyapunov_weight = v.nonnegative("lyapunov_weight", lyapunov_weight)
        env_w = float(venv.get_attr("config", [0])[0].effort_weight)
        total = env_w if effort_weight is None else v.nonnegative("effort_weight", effort_weight)
        self.effort_weight = total
        self._extra_effort = total - env_w
        self.rate_clip = v.positive("rate_clip", rate_clip)
        self.d0 = v.positive("d0", d0)

        self._dyn = dyn
        self.params = venv.get_attr("params", [0])[0]
        self.n_steps = int(venv.get_attr("steps_per_period", [0])[0])
        self._tab = dyn.mesh_tables(self.params, self.n_steps)
        self._coef = np.tile(self.params.pack(), (2 * self.num_envs, 1))
        self._e = np.full(dyn.N_STATE, 1.0 / math.sqrt(dyn.N_STATE))
        self._x = np.zeros((self.num_envs, dyn.N_STATE))
        self._y = np.zeros((self.num_envs, dyn.N_STATE))
        self.last_rates = np.zeros(self.num_envs)

    def _states(self) -> np.ndarray:
        vals = self.venv.get_attr("state")
        first = np.asarray(vals[0], dtype=np.float64)
        if first.ndim == 2:  # the native adapter returns the (n, 14) batch per index
            return first.copy()
        return np.stack([np.asarray(s, dtype=np.float64) for s in vals])

    def _restart(self, idx) -> None:
        states = self._states()
        self._x[idx] = states[idx]
        self._y[idx] = states[idx] + self.d0 * self._e

    def reset(self):
        """Reset the envs and start a twin beside every sub-env."""
        obs = self.venv.reset()
        self._restart(np.arange(self.num_envs))
        return obs

    def step_wait(self):
        """Step, advance the twins under the step's Ω_k and Δξ, and shape the reward."""
        dyn = self._dyn
        obs, rewards, dones, infos = self.venv.step_wait()
        n = self.num_envs
        om = np.stack([np.asarray(info["mesh_frequencies"], dtype=np.float64).reshape(-1)
                       for info in infos])
        dxi = np.array([float(info["delta_xi"]) for info in infos])
        self._coef[:n, dyn.C_DXI] = dxi
        self._coef[n:, dyn.C_DXI] = dxi
        both = np.concatenate([self._x, self._y])
        pts = dyn.period_map_batch(both, np.concatenate([om, om]), self._coef, self._tab,
                                   self.n_steps, record=1)
        x1, y1 = pts[:n, -1], pts[n:, -1]
        dist = np.linalg.norm(y1 - x1, axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            rate = np.log(dist / self.d0)
        rate = np.where(np.isfinite(rate), rate, self.rate_clip)
        rate = np.clip(rate, -self.rate_clip, self.rate_clip)
        self.last_rates = rate
        effort = np.array([float(info["effort"]) for info in infos])
        shaped = rewards - self.lyapunov_weight * rate - self._extra_effort * effort
        ok = dist > 0
        self._x = x1
        scale = np.where(ok, self.d0 / np.where(ok, dist, 1.0), 0.0)[:, None]
        self._y = x1 + (y1 - x1) * scale
        self._y[~ok] = x1[~ok] + self.d0 * self._e
        finished = np.flatnonzero(dones)
        if finished.size:
            self._restart(finished)
        return obs, shaped.astype(np.float32), dones, infos
