"""A reverse curriculum of start states near the target orbit (Florensa et al. 2017): ``ppo-orbit``.

Training episodes start near the unstable periodic orbit the agent should hold, and
farther out as it succeeds there; deployment is the ordinary closed loop from the env's
own resets, reading the observation only. The starts read the simulator's state
(``set_state``), which no real gearbox offers, so the record is
``READS = {"training_reads": ["orbit-resets"], ...}``.

:class:`OrbitStartVecEnv` (the zoo's ``vec_env_wrapper`` of ``ppo-orbit.yml``):

- **The orbit.** ``gear_env.analysis.upo.search_periodic_orbit`` at the env's ω0 (the
  middle of an ω0 range) with the env's model and RK4 steps, of period ``period``
  (default 4: the orbit ``ogy-delay`` identifies and the ceilings hold at ω0 = 1.2 with
  v1's 1 % band; at that ω0 the period-1 and period-2 saddles lie outside the attractor).
- **A start.** After the env's own reset (its warm-up, Δω stream and sensor noise stay
  the env's), the 14-state becomes ``x*_j + ρ u`` with j uniform over the orbit's p
  points, u uniform on the unit sphere of R^14 and ρ ~ U(0, r): within distance r of
  the orbit (Euclidean, half-backlash units). The Poincaré window is rewritten as the
  orbit's points before x*_j (the gear on the orbit until then) and the observation
  recomputed from it (``gear_env.envs.state.reobserve``).
- **Outward.** r climbs the ladder ``radii`` (default 0.01 · 2^k, k = 0..7: 0.01 to
  1.28) one rung each time ``advance`` (0.5) of the last ``window`` (32) episodes started
  at the current rung end on the orbit: the episode's last 14-state within
  ``success_radius`` (0.1) of an orbit point (privileged too, as the starts). The
  observation's own periodicity tests do not separate here: at v1's noise 32 of 32
  uncontrolled Fixed-train episodes end with ``info["period"] > 0`` and a dispersion of
  0.016-0.056, the range of episodes that ogy-delay holds (0.020-0.033). A share ``env_resets`` (0.25) of the
  episodes keeps the env's own start throughout, so the task itself is never unseen.
  **Known limit, measured at v1:** on Fixed-train-small-v1 the uncontrolled attractor
  lies close to this orbit in the 14-state's Euclidean norm: the env's own starts are a
  median 0.037 from it, and 31 of 32 uncontrolled episodes end within 0.1 (median 0.043).
  So the default ladder starts at the attractor's own scale and the default success test
  passes on chaos there (a 100k-step run moved one rung out on the first episodes); a
  ladder and a success radius well below 0.04 are needed, not yet measured.
  This is Florensa et al.'s idea (start where the goal is reached, move the starts out as
  the policy masters them) with a radius ladder instead of their Brownian expansion of
  "good" starts.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper

from gear_env import _validate as v
from gear_env import dynamics as dyn

#: What ``ppo-orbit`` reads in training (issue 27's "learned" record).
READS = {"training_reads": ["orbit-resets"], "teacher": None, "hybrid": False}
#: The default ladder of start radii (half backlashes): 0.01 to 1.28.
RADII = tuple(0.01 * 2.0**k for k in range(8))


def target_orbit(config, *, period: int = 4):
    """The period-``period`` unstable orbit of the env ``config`` (an ``EnvConfig``) at its ω0."""
    from gear_env.analysis import upo  # the analysis loads only when a curriculum is built

    omega0 = config.omega0
    if isinstance(omega0, str):
        raise ValueError(f"`omega0` must be a number or a range for an orbit curriculum, got "
                         f"{omega0!r}.")
    omega = float(np.mean(omega0)) if isinstance(omega0, (tuple, list)) else float(omega0)
    return upo.search_periodic_orbit(omega, periods=(v.integer_at_least("period", period, 1),),
                                     params=config.params(),
                                     steps_per_period=int(config.steps_per_period))


class OrbitStartVecEnv(VecEnvWrapper):
    """Start training episodes near the target orbit, farther out as the agent succeeds.

    Args:
        venv: The SB3 adapter of the native vector env (``GearSB3VecEnv``).
        period: The orbit's period.
        radii: The ladder of start radii, increasing.
        window: Episodes at a rung that decide whether to move out.
        advance: Success rate over ``window`` that moves the starts one rung out.
        env_resets: Share of episodes that keep the env's own start.
        success_radius: An episode succeeds when its last state is this close to the orbit.
        seed: Seeds the curriculum's own draws (phase, direction, radius, which episodes
            keep the env's start).
    """

    def __init__(self, venv, *, period: int = 4, radii=RADII, window: int = 32,
                 advance: float = 0.5, env_resets: float = 0.25, success_radius: float = 0.1,
                 seed: int = 0):
        super().__init__(venv)
        self.native = getattr(venv, "venv", None)
        if not hasattr(self.native, "set_state"):
            raise ValueError(f"`venv` must be the SB3 adapter of the native vector env (its "
                             f"set_state places the starts), got {type(venv).__name__}.")
        self.radii = tuple(v.positive("radii", r) for r in radii)
        if not self.radii or list(self.radii) != sorted(self.radii):
            raise ValueError(f"`radii` must be a non-empty increasing sequence, got {radii!r}.")
        self.window = v.integer_at_least("window", window, 1)
        self.advance = v.in_range("advance", advance, 0.0, 1.0)
        self.env_resets = v.in_range("env_resets", env_resets, 0.0, 1.0)
        self.success_radius = v.positive("success_radius", success_radius)
        self.rng = np.random.default_rng(v.integer_at_least("seed", seed, 0))
        self.orbit = target_orbit(self.native.config, period=period)
        keys = getattr(venv, "info_keys", ())
        if keys is not None and "state" not in keys:
            venv.info_keys = (*keys, "state")  # a finished episode's last state, for success
        self.level = 0
        self.results: deque[bool] = deque(maxlen=self.window)
        self.start_level = np.full(self.num_envs, -1)  # the rung of each episode, -1: env's own
        self.starts: list[tuple[int, float]] = []  # (rung, distance) of every orbit start

    @property
    def radius(self) -> float:
        """The current start radius."""
        return self.radii[self.level]

    def record(self, success: bool) -> None:
        """One finished episode started at the current rung; move out when ``advance`` is met."""
        self.results.append(bool(success))
        if (len(self.results) == self.window and self.level + 1 < len(self.radii)
                and np.mean(self.results) >= self.advance):
            self.level += 1
            self.results.clear()

    def distance(self, x: np.ndarray) -> float:
        """The distance of a 14-state to the nearest point of the orbit."""
        return float(np.min(np.linalg.norm(self.orbit.points - np.asarray(x)[None, :], axis=1)))

    def _place(self, idx: np.ndarray, obs: np.ndarray) -> np.ndarray:
        """Move the episodes ``idx`` (just reset) to starts near the orbit; their new obs."""
        from gear_env.envs.state import reobserve  # the env's state module (numba) loads lazily

        orbit = self.orbit.points
        p = orbit.shape[0]
        chosen = [i for i in idx if self.rng.random() >= self.env_resets]
        self.start_level[idx] = -1
        if not chosen:
            return obs
        state = self.native.get_state()
        cfg = self.native.config
        length = state.win.shape[1]
        for i in chosen:
            j = int(self.rng.integers(p))
            u = self.rng.standard_normal(dyn.N_STATE)
            rho = self.radius * self.rng.random()
            x = orbit[j] + rho * u / np.linalg.norm(u)
            state.x[i] = x
            state.y[i] = x + 1e-8 / np.sqrt(dyn.N_STATE)  # reward="lyapunov"'s twin, as at reset
            back = [(j - m) % p for m in range(length - 1, 0, -1)]  # the orbit before x*_j
            state.win[i, :-1] = orbit[back][:, [dyn.X13, dyn.X14]]
            state.win[i, -1] = x[[dyn.X13, dyn.X14]]
            self.start_level[i] = self.level
            self.starts.append((self.level, float(np.linalg.norm(x - orbit[j]))))
        reobserve(cfg, state)
        self.native.set_state(state)
        obs = np.array(obs, copy=True)
        obs[chosen] = state.obs[chosen]
        return obs

    def reset(self):
        """Reset every sub-env, then place the curriculum's starts."""
        obs = self.venv.reset()
        return self._place(np.arange(self.num_envs), obs)

    def step_wait(self):
        """Step; a finished orbit-started episode is scored, new episodes are placed."""
        obs, rewards, dones, infos = self.venv.step_wait()
        idx = np.flatnonzero(dones)
        for i in idx:
            if self.start_level[i] == self.level:
                self.record(self.distance(infos[i]["state"]) <= self.success_radius)
        if idx.size:
            obs = self._place(idx, obs)
        return obs, rewards, dones, infos
