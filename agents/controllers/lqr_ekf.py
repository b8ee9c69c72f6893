"""``lqr-ekf``: periodic LQR on an extended-Kalman-filter estimate of the 14-state.

Reads: the model and the observation (``reads = "model"``), never the env's state.

``lqr`` (:class:`agents.controllers.ceilings.LQR`) reads the true 14-state. On a split
that observes only a noisy x13 (Sensing) that ceiling says nothing about what the
observation allows. This controller is the model-based answer to that question, the
separation principle's LQG: the same orbit and gains as ``lqr``, applied to the state
estimate of an extended Kalman filter that is fed only what the observation holds.

Each step, with x̂ and P the estimate and its covariance:

1. **Predict** over the mesh period just run: x̂ ← F(x̂; Ω), P ← A P Aᵀ + q b_Ω b_Ωᵀ, with
   Ω = ω0 (1 + max_detuning a) and Δξ = max_damping (a + 1)/2 for the action a the env
   applied (the observation's last action, after any rate limit), and F, A = ∂F/∂x, b_Ω = ∂F/∂Ω from
   :func:`gear_env.analysis.upo.map_jacobian` (the kernel's map); q is the variance of
   the mesh-frequency noise Δω (the env's, as the model-based controllers design for).
2. **Update** with the newest x13 reading y of the observation: the scalar Kalman gain
   k = P e₁₃ / (P₁₃,₁₃ + σ²), x̂ ← x̂ + k (y − x̂₁₃), P ← (I − k e₁₃ᵀ) P (I − k e₁₃ᵀ)ᵀ + σ² k kᵀ
   (Joseph form), σ the sensor's noise (``EnvInfo.sensor_noise``, its specification).
3. **Control**: ``lqr``'s law on x̂ (a = clip(K_i (x̂ − x*_i)) inside the radius).

The filter starts each episode at the mean of the uncontrolled attractor at ω0 with its
covariance (a noise-free run of the model after the env's warm-up, cached per ω0): the
prior of an observer that knows the model but not the episode. With a clean sensor and
the full observation it still reads only x13, so it is never better informed than an
agent.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from agents.controllers.base import EnvInfo
from agents.controllers.ceilings import LQR
from agents.controllers.privileged import OGY_PERIODS, OGY_RADIUS
from gear_env import _validate as v

#: Index of x13 (the transmission error x_n) in the 14-state.
X13 = 12
#: lqg_floor's least sensor σ: its σ = 0 is this (states are O(0.1-1); the floor's RMS
#: action at 1e-6 and at 1e-4 differ by 0.1 % on that period-12 orbit, measured).
SIGMA_FLOOR = 1e-6
#: Periods of the uncontrolled run whose mean and covariance are the filter's prior.
PRIOR_POINTS = 2000

_PRIOR_CACHE: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


def attractor_prior(info: EnvInfo, omega0: float) -> tuple[np.ndarray, np.ndarray]:
    """``(mean, covariance)`` of the uncontrolled, noise-free attractor at ``omega0``."""
    from gear_env import dynamics as dyn  # keeps `import agents` light: this loads numba

    key = (info.params, round(float(omega0), 6), info.steps_per_period, info.warmup_periods)
    if key not in _PRIOR_CACHE:
        pts = dyn.period_map(np.zeros(dyn.N_STATE),
                             np.full(info.warmup_periods + PRIOR_POINTS, float(omega0)),
                             params=info.params, steps_per_period=info.steps_per_period,
                             record=PRIOR_POINTS)
        _PRIOR_CACHE[key] = (pts.mean(axis=0), np.cov(pts.T))
    return _PRIOR_CACHE[key]


class EKFLQR(LQR):
    """Periodic LQR (``lqr``'s orbit and gains) on an EKF estimate from the observed x13.

    Reads: the model and the observation (``reads = "model"``); the env's state never.

    Args:
        info: The env (its sensor noise, band and model).
        env: Unused (accepted as the other model-based controllers' signature is); the
            filter never reads the env's state.
        radius: Neighbourhood radius of the LQR law (``OGY_RADIUS``).
        periods: Periods tried for the orbit, lowest first.
        weight: The LQR action weight.
        sensor_noise: The σ the filter assumes; default the env's (``info.sensor_noise``).
            A clean sensor (σ = 0) gets a floor of 1e-6.
    """

    name = "lqr-ekf"
    reads = "model"

    def __init__(self, info: EnvInfo, *, env=None, radius: float = OGY_RADIUS,
                 periods=OGY_PERIODS, weight: float = 1.0, sensor_noise: float | None = None):
        super().__init__(info, state_fn=self._estimate, radius=radius, periods=periods,
                         weight=weight)
        sigma = info.sensor_noise if sensor_noise is None else v.nonnegative(
            "sensor_noise", sensor_noise)
        self.sensor_noise = float(sigma)
        self._r = max(self.sensor_noise, 1e-6) ** 2
        self._q = info.fixed_variance()
        self._a_index = info.omega0_index - info.action_dim  # the last applied action
        self.xhat: np.ndarray | None = None
        self.cov: np.ndarray | None = None

    def _estimate(self) -> np.ndarray:
        return self.xhat

    def on_reset(self, reset_info) -> None:
        """A new episode: the filter restarts from the attractor prior (the info is not read)."""
        self.xhat = self.cov = None

    def reset(self, seed: int | None = None) -> None:
        """Start a new evaluation: counters to zero, the filter to its prior."""
        super().reset(seed)
        self.xhat = self.cov = None

    def for_twin(self, env) -> EKFLQR:
        """An independent copy (its own filter, the shared gains) for the judge's twin env."""
        twin = super().for_twin(env)  # LQR's copy; its state_fn is still bound to this one
        twin.state_fn = twin._estimate
        return twin

    def _to_prior(self, omega0: float) -> None:
        mean, cov = attractor_prior(self.info, omega0)
        self.xhat, self.cov = mean.copy(), cov.copy()

    def _filter(self, obs: np.ndarray) -> None:
        from gear_env.analysis import upo  # keeps `import agents` light: this loads numba

        omega0 = float(self.info.omega0_of(obs)[0])
        y = float(self.info.x13(obs)[0, -1])
        if self.xhat is None:
            self._to_prior(omega0)
        else:
            a = obs[0, self._a_index:self._a_index + self.info.action_dim]
            fi, di = self.info.freq_index, self.info.damp_index
            omega = omega0 * (1.0 + self.info.max_detuning * float(a[fi])) if fi is not None \
                else omega0
            dxi = 0.5 * self.info.max_damping * (float(a[di]) + 1.0) if di is not None else 0.0
            fx, jac, b_om, _ = upo.map_jacobian(
                self.xhat, omega, params=self.info.params,
                steps_per_period=self.info.steps_per_period, delta_xi=max(dxi, 0.0))
            if not np.all(np.isfinite(fx)):  # a diverged estimate: back to the prior
                self._to_prior(omega0)
            else:
                self.xhat = fx
                self.cov = jac @ self.cov @ jac.T + self._q * np.outer(b_om, b_om)
        p = self.cov
        gain = p[:, X13] / (p[X13, X13] + self._r)
        self.xhat = self.xhat + gain * (y - self.xhat[X13])
        ikh = np.eye(p.shape[0])
        ikh[:, X13] -= gain
        p = ikh @ p @ ikh.T + self._r * np.outer(gain, gain)
        self.cov = 0.5 * (p + p.T)

    def _act(self, obs):
        if obs.shape[0] != 1:
            raise ValueError(f"`observation` must be one env's for agent 'lqr-ekf' (one filter), "
                             f"got a batch of {obs.shape[0]}.")
        self._filter(obs)
        return super()._act(obs)

    def describe(self):
        """Settings for the results page."""
        return {**super().describe(), "sensor_noise": self.sensor_noise,
                "prior_points": PRIOR_POINTS,
                "estimate_spread": (None if self.cov is None
                                    else float(math.sqrt(max(np.trace(self.cov), 0.0))))}


def estimate_errors(env, *, steps: int, seed: int, action_seed: int) -> np.ndarray:
    """The filter's error ‖x̂ − x‖ at each of ``steps`` steps of uniform random actions.

    A diagnostic of the estimate alone (no control): the env reset with ``seed``, the
    actions drawn from ``action_seed``, each error taken after the step's update, against
    the env's true state (which only this diagnostic reads).
    """
    steps = v.integer_at_least("steps", steps, 1)
    ctrl = EKFLQR(EnvInfo.from_env(env), env=env)
    obs, info = env.reset(seed=seed)
    ctrl.on_reset(info)
    rng = np.random.default_rng(action_seed)
    shape = env.action_space.shape
    errors = np.empty(steps)
    for k in range(steps):
        ctrl._filter(np.asarray(obs, dtype=np.float64)[None, :])
        errors[k] = np.linalg.norm(ctrl.xhat - env.unwrapped.state)
        obs, *_ = env.step(rng.uniform(-1.0, 1.0, size=shape).astype(np.float32))
    return errors


@dataclasses.dataclass(frozen=True)
class LQGFloor:
    """The stationary linear-Gaussian closed loop of :func:`lqg_floor` (RMS over the orbit).

    Attributes:
        rms_action: √E a², in band units (the band allows at most 1).
        rms_deviation: √E ‖δx‖², the state's distance from the orbit.
        rms_error: √E ‖x̂ − x‖², the optimal filter's error.
        cycles: Sweeps around the orbit until stationary.
        peak_rms_action: √(max_i E a_i²), the RMS action at the orbit's costliest phase i.
            The band clips each action, so a phase above 1 saturates most of the time
            even where the mean over the phases (``rms_action``) is inside the band.
    """

    rms_action: float
    rms_deviation: float
    rms_error: float
    cycles: int
    peak_rms_action: float


def lqg_floor(orbit, b_action: np.ndarray, gains: np.ndarray, *, process_variance: float,
              sensor_noise: float, observe: int | None = X13, rtol: float = 1e-10,
              max_cycles: int = 100_000) -> LQGFloor:
    """The least action power that holds ``orbit`` from a noisy reading of one state.

    The linearised orbit δx_{k+1} = A_i δx_k + b_i a_k + b_Ω,i w_k (i = k mod p, w ~ N(0,
    ``process_variance``), the mesh-frequency noise), observed as y_k = δx_k[observe] + v_k
    (v ~ N(0, ``sensor_noise``²)), is held by a = K_i x̂ with x̂ the Kalman filter's
    estimate (the optimal one here). The filter's covariance follows the periodic Riccati
    recursion, and the estimate's covariance X the closed loop A_i + b_i K_i driven by the
    innovations:

        P⁺ = P⁻ − P⁻hhᵀP⁻ / s,   s = hᵀP⁻h + σ²,   X ← X + s l lᵀ (l = P⁻h / s),
        P⁻ ← A P⁺ Aᵀ + q b_Ω b_Ωᵀ,   X ← (A + bK) X (A + bK)ᵀ.

    Then E a² = K X Kᵀ and E ‖δx‖² = tr(X + P⁺). With the gains of a large action weight
    (``agents.controllers.privileged._lqr_gains``, which at this orbit's scale are the
    minimum-energy gains whatever the weight), this is the LQG optimum. No causal law that
    reads the same observation holds the linearised orbit, in the stationary regime, with
    less action power. A band |a| ≤ 1 allows E a² ≤ 1, so ``rms_action > 1`` means no
    observation-reading controller can hold this orbit there. ``peak_rms_action`` is the
    same loop's RMS action at its costliest phase (of these gains, not a bound).

    Args:
        orbit: A ``gear_env.analysis.upo`` orbit (``period``, ``jacobians``, ``d_omega``).
        b_action: (p, n) the map's derivative in the action at each point.
        gains: (p, n) the feedback gains K_i.
        process_variance: Variance of the mesh-frequency noise per period.
        sensor_noise: The sensor's σ (> 0 keeps the recursion regular; it is floored at
            ``SIGMA_FLOOR``: at σ = 1e-9 a period-12 orbit's recursion at ω0 = 1.2 never
            settled to ``rtol``, measured).
        observe: Index of the observed state (x13), or None for the true state: then there
            is no filter (x̂ = x, ``sensor_noise`` unused), and the floor is what holding
            the orbit costs against the mesh-frequency noise alone.
        rtol: Stop when a cycle changes every RMS by less than this, relatively.
        max_cycles: Raise when not stationary after this many cycles.

    Raises:
        ValueError: If the closed loop does not settle (an unstabilised orbit).
    """
    q = v.nonnegative("process_variance", process_variance)
    r = max(v.nonnegative("sensor_noise", sensor_noise), SIGMA_FLOOR) ** 2
    p, n = int(orbit.period), np.shape(orbit.jacobians)[-1]
    h = np.zeros(n)
    if observe is not None:
        h[observe] = 1.0
    est = np.zeros((n, n))
    cov = np.zeros((n, n)) if observe is None else np.eye(n) * 1e-4  # true state: nothing to filter
    max_cycles = v.integer_at_least("max_cycles", max_cycles, 1)
    with np.errstate(over="ignore", invalid="ignore"):  # an unstable loop overflows: refused below
        last = None
        for cycle in range(1, max_cycles + 1):
            acts, devs, errs = [], [], []
            for i in range(p):
                if observe is None:
                    post = cov
                else:
                    s = float(h @ cov @ h) + r
                    gain = cov @ h / s
                    post = cov - np.outer(gain, h @ cov)
                    post = 0.5 * (post + post.T)
                    est = est + s * np.outer(gain, gain)
                acts.append(float(gains[i] @ est @ gains[i]))
                devs.append(float(np.trace(est + post)))
                errs.append(float(np.trace(post)))
                a, closed = orbit.jacobians[i], orbit.jacobians[i] + np.outer(b_action[i], gains[i])
                kick = q * np.outer(orbit.d_omega[i], orbit.d_omega[i])
                if observe is None:  # the noise enters the (known) state itself
                    est = closed @ est @ closed.T + kick
                else:
                    est = closed @ est @ closed.T
                    cov = a @ post @ a.T + kick
            now = np.sqrt([np.mean(acts), np.mean(devs), np.mean(errs)])
            if not np.all(np.isfinite(now)):
                break
            if last is not None and np.all(np.abs(now - last) <= rtol * np.maximum(np.abs(now), 1e-300)):
                return LQGFloor(float(now[0]), float(now[1]), float(now[2]), cycle,
                                float(np.sqrt(max(acts))))
            last = now
    raise ValueError(f"`gains` must stabilise the orbit for the LQG floor: the closed loop did "
                     f"not settle in {max_cycles} cycles.")
