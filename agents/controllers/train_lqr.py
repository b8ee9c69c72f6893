"""The privileged ceiling of the two-stage env: periodic LQR on the train's true 30-state.

``train-lqr`` is the single pair's ``lqr`` (``agents.controllers.ceilings.LQR``) for
``gear_env/TwoStage-v0``: the same periodic Riccati gains (``privileged._lqr_gains``,
which only needs an orbit's points and Jacobians), around an unstable periodic orbit of
the train's common-period map found by ``gear_env.analysis.train_upo`` (Newton from
close returns of the uncontrolled motion, variance 0, at the ω0 in force). It
reads the model (the env's ``TwoStageParams``) and the env's true 30-state every step
(``reads = "model+true state"``), nothing of the episode's noise.

Which orbit: the lowest period p whose orbit the uncontrolled motion visits often
enough (``ogy_design``'s rule: within ``radius`` with an LQR action inside the band in
at least ``min_reach`` of 1000 common periods). At ω0 = 1.2 (N = 128) the period-1
orbit (multiplier 5.16) lies 0.20 away from every point of the attractor and is
rejected; the period-2 orbit (multiplier 1.89) is within 0.05 of it 18 % of the time
(measured), so it is used.
"""

from __future__ import annotations

import copy
import dataclasses

import numpy as np

from agents.controllers.base import Controller, EnvInfo
from agents.controllers.privileged import OGY_MIN_REACH, OGY_PERIODS, OGY_RADIUS, _lqr_gains
from gear_env import _validate as v
from gear_env.analysis.train_upo import TrainOrbit, search_train_orbit

_DESIGNS: dict[tuple, TrainLQRDesign | None] = {}
#: Common periods of uncontrolled motion before the orbit search's 1000 points. After the
#: env's 100-period warm-up the closest returns first lead Newton to a period-2 orbit of
#: multiplier 5.12 that the motion visits 2.2 % of the time; after 200 to the period-2
#: orbit of multiplier 1.89 that it visits 15 % of the time (measured at ω0 = 1.2, 1 %).
DESIGN_TRANSIENT = 200


@dataclasses.dataclass(frozen=True)
class TrainLQRDesign:
    """An orbit of the train's map, the action's column b_i and the periodic-LQR gains K_i."""

    orbit: TrainOrbit
    b_action: np.ndarray
    gains: np.ndarray
    reach: float

    def action(self, x: np.ndarray) -> tuple[float, float]:
        """``(distance to the nearest orbit point, K_i (x − x*_i))``."""
        d = x[None, :] - self.orbit.points
        dist = np.linalg.norm(d, axis=1)
        i = int(np.argmin(dist))
        return float(dist[i]), float(self.gains[i] @ d[i])


def train_lqr_design(params, omega0: float, *, max_detuning: float, steps_per_period: int,
                     transient: int, radius: float = OGY_RADIUS, weight: float = 1.0,
                     periods=OGY_PERIODS, min_reach: float = OGY_MIN_REACH) -> TrainLQRDesign:
    """The periodic LQR of the input-speed action around the lowest usable orbit (cached).

    ∂F/∂a = ∂F/∂Ω1 · ω0 · max_detuning (a detunes every stage-1 period of the common
    period). Raises ``ValueError`` if no orbit of ``periods`` is usable.
    """
    omega0 = round(v.positive("omega0", omega0), 6)
    key = (params, omega0, max_detuning, steps_per_period, transient, radius, weight,
           tuple(periods), min_reach)
    if key in _DESIGNS:
        return _DESIGNS[key]
    found: dict[str, TrainLQRDesign] = {}

    def accept(orbit, traj):
        b = orbit.d_omega * omega0 * max_detuning
        try:
            gains = _lqr_gains(orbit, b, weight)
        except ValueError:
            return False
        d = TrainLQRDesign(orbit, b, gains, 0.0)
        acts = np.array([d.action(x) for x in traj])
        reach = float(np.mean((acts[:, 0] <= radius) & (np.abs(acts[:, 1]) <= 1.0)))
        found["design"] = dataclasses.replace(d, reach=reach)
        return reach >= min_reach

    search_train_orbit(omega0, periods=periods, params=params, steps_per_period=steps_per_period,
                       transient=transient, accept=accept)
    _DESIGNS[key] = found["design"]
    return found["design"]


class TrainLQR(Controller):
    """Periodic LQR on the two-stage train's 30-state at its usable unstable orbit.

    Reads: the model and the env's true 30-state (privileged, ``reads = "model+true state"``).

    Inside ``radius`` of the nearest orbit point x*_i the action is a = clip(K_i (x − x*_i),
    −1, 1), else no control. Needs ``control="frequency"`` and ``periods_per_step=1``.

    Args:
        info: ``EnvInfo.from_env(env)``.
        env: The two-stage env whose state (``env.unwrapped.state``) and ω0 in force
            (``env.unwrapped.omega0``, also in the observation) are read.
        radius: Neighbourhood radius (the single pair's OGY_RADIUS, 0.05).
        weight: The LQR action weight against ‖δx‖².
    """

    name = "train-lqr"
    reads = "model+true state"

    def __init__(self, info: EnvInfo, *, env, radius: float = OGY_RADIUS, weight: float = 1.0):
        super().__init__(info)
        if info.control != "frequency" or info.periods_per_step != 1:
            raise ValueError(f"`env` must have control='frequency' and periods_per_step=1 for "
                             f"agent 'train-lqr', got control={info.control!r} and "
                             f"periods_per_step={info.periods_per_step}.")
        self.u = env.unwrapped
        self.radius = v.positive("radius", radius)
        self.weight = v.positive("weight", weight)
        self.active_steps = 0
        self.steps = 0

    def design(self) -> TrainLQRDesign:
        """The design at the env's ω0 in force."""
        cfg = self.u.config
        return train_lqr_design(cfg.train, self.u.omega0, max_detuning=cfg.max_detuning,
                                steps_per_period=cfg.steps_per_period,
                                transient=DESIGN_TRANSIENT, radius=self.radius,
                                weight=self.weight)

    def reset(self, seed: int | None = None) -> None:
        """Zero the activity counters."""
        self.active_steps = 0
        self.steps = 0

    def _act(self, obs):
        d = self.design()
        dist, a = d.action(np.asarray(self.u.state, dtype=np.float64))
        self.steps += 1
        if not (dist <= self.radius and np.isfinite(a)):
            return np.zeros((1, 1))
        self.active_steps += 1
        return np.array([[min(max(a, -1.0), 1.0)]])

    def for_twin(self, env) -> TrainLQR:
        """A copy reading ``env``'s state (the design cache is process-wide)."""
        u, self.u = self.u, None
        try:
            twin = copy.deepcopy(self)
        finally:
            self.u = u
        twin.u = env.unwrapped
        return twin

    def describe(self):
        """Settings for the results page."""
        d = self.design()
        return {**super().describe(), "radius": self.radius, "weight": self.weight,
                "period": d.orbit.period, "multiplier": float(abs(d.orbit.multipliers[0])),
                "reach": d.reach}
