"""Privileged ceilings: model-based controllers that read the true state (and plant).

These define what feedback on the full state can achieve on a task, the "1" of a
suite split's score. None of them is something a learned agent competes with on equal
terms: each reads the simulator's 14-state every step (``env.unwrapped.state``), and the
``oracle`` also reads the episode's drawn plant and ω0, which ``plant=`` hides from the
agent. ``agents.evaluate --agent NAME`` accepts every name below.

========================  ==============================================================
name                      what it does (``reads``)
========================  ==============================================================
``ogy``                   classic OGY kicks on the nominal model's orbit
                          (model + true state; :class:`agents.controllers.OGY`)
``ogy-saturated``         OGY whose kicks larger than the band are clipped to it instead
                          of skipped (model + true state)
``lqr``                   periodic LQR on all 14 states around the nominal model's
                          unstable periodic orbit (model + true state)
``oracle``                periodic LQR designed per episode on that episode's true drawn
                          plant and ω0 (model + true state + true plant)
========================  ==============================================================

Design cost: an orbit search and a Riccati sweep take ~1 - 3 s per new (Ω, plant); the
designs are cached process-wide by (Ω to 1e-6, model), so a task whose ω0 or plant varies
per episode pays one design per episode. The oracle records the wall time of each of its
designs in ``describe()["design_seconds"]``.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from agents.controllers import OGY, OGY_PERIODS, OGY_RADIUS, EnvInfo, _lqr_gains, ogy_design

#: The privileged names this module adds to ``agents.controllers.CONTROLLER_NAMES``.
CEILING_NAMES = ("ogy-saturated", "lqr", "oracle")
#: Every controller name that reads the env's true state (needs ``env=``).
PRIVILEGED_NAMES = ("ogy", *CEILING_NAMES)

# Periodic-LQR gains, process-wide, per (EnvInfo, action weight): {(Ω, p, kind): gains}
# (EnvInfo holds the model and the band, which scales ∂F/∂a).
# OGY keeps its own per instance; sharing them lets the closed-loop judge's twin and
# later evaluations reuse a design instead of repeating the Riccati sweep.
_LQR_CACHE: dict[tuple, dict[tuple, np.ndarray]] = {}


def clear_lqr_cache() -> None:
    """Forget every cached periodic-LQR gain."""
    _LQR_CACHE.clear()


class ClassicOGY(OGY):
    """Classic OGY kicks (privileged: reads the model and the true 14-state)."""

    reads = "model+true state"

    def describe(self):
        """Settings for the results page, with what the controller reads."""
        return {**super().describe(), "reads": self.reads}


class SaturatedOGY(ClassicOGY):
    """OGY with kicks beyond the band clipped to it (privileged: model + true 14-state).

    Inside the neighbourhood radius the OGY kick K_i δx is applied even when it exceeds
    the band, clipped to ±1 (``OGY(saturate=True)``): at small authority the classic law
    almost never finds a kick inside the band, the saturated one pushes towards the
    stable manifold with what it has.
    """

    name = "ogy-saturated"

    def __init__(self, info: EnvInfo, *, env=None, state_fn=None, radius: float = OGY_RADIUS,
                 periods=OGY_PERIODS):
        super().__init__(info, env=env, state_fn=state_fn, radius=radius, periods=periods,
                         saturate=True)


class LQR(ClassicOGY):
    """Periodic LQR on the 14-state at the nominal model's UPO (privileged: model + true state).

    ``OGY(law="lqr")``: around the lowest-period unstable orbit of the env's nominal
    model (:func:`agents.controllers.ogy_design`), the action is a = clip(K_i δx) with
    the periodic-Riccati gains of ``agents.controllers._lqr_gains`` (action weight
    ``weight`` against ‖δx‖²), applied whenever ‖δx‖ ≤ ``radius``.
    """

    name = "lqr"

    def __init__(self, info: EnvInfo, *, env=None, state_fn=None, radius: float = OGY_RADIUS,
                 periods=OGY_PERIODS, weight: float = 1.0):
        super().__init__(info, env=env, state_fn=state_fn, radius=radius, periods=periods,
                         law="lqr", weight=weight)
        self._lqr = _LQR_CACHE.setdefault((info, self.weight), {})

    def for_twin(self, env):
        """A copy reading ``env``'s state, sharing the process-wide gains."""
        twin = super().for_twin(env)
        twin._lqr = self._lqr
        return twin


def _plant_reader(env):
    """A callable returning ``(ω0 in force, the episode's ModelParams)`` of ``env``."""
    u = env.unwrapped

    def plant_fn():
        return u.omega0, u.episode_params

    return plant_fn


class PlantOracle(LQR):
    """Periodic LQR designed on each episode's true plant (privileged: model + true state + true plant).

    Like ``lqr``, but the orbit and the gains are those of the episode's own model
    (``env.unwrapped.episode_params``: the ``plant=`` draws of μ, the damping scale,
    f_at and the stiffness mode, hidden from the agent) at the true ω0 in force
    (``env.unwrapped.omega0``, not the float32 observation). A new (ω0, plant) costs one
    design (orbit search and Riccati sweep), timed in ``design_seconds``; designs are
    cached process-wide per (Ω to 1e-6, model).

    Args:
        info: The env.
        env: The env whose state and plant are read (single env).
        state_fn: Alternative to ``env`` for the state: a callable returning the (14,) state.
        plant_fn: Alternative to ``env`` for the plant: a callable returning
            ``(ω0, ModelParams)``.
        radius: Neighbourhood radius.
        periods: Periods tried for the orbit, lowest first.
        weight: The LQR action weight.
    """

    name = "oracle"
    reads = "model+true state+true plant"

    def __init__(self, info: EnvInfo, *, env=None, state_fn=None, plant_fn=None,
                 radius: float = OGY_RADIUS, periods=OGY_PERIODS, weight: float = 1.0):
        super().__init__(info, env=env, state_fn=state_fn, radius=radius, periods=periods,
                         weight=weight)
        if plant_fn is None:
            if env is None:
                raise ValueError("`env` must be given for agent 'oracle': it reads the "
                                 "episode's true plant, got None.")
            plant_fn = _plant_reader(env)
            self._plant_from_env = True
        else:
            self._plant_from_env = False
        self.plant_fn = plant_fn
        self.design_seconds: list[float] = []  # wall time of each new design
        self._seen: set[tuple] = set()
        self._last: tuple | None = None  # (key, design) of the last step

    def design(self, omega0: float):
        """The design of the true (ω0, plant) in force; ``omega0`` (observed) is unused."""
        w, params = self.plant_fn()
        key = (round(float(w), 6), params)
        if self._last is not None and self._last[0] == key:
            return self._last[1]
        d = self._design(*key)
        self._last = (key, d)
        return d

    def _design(self, w: float, params):
        key = (w, params)
        if key in self.no_orbit:
            return None
        info = dataclasses.replace(self.info, params=params)
        self._lqr = _LQR_CACHE.setdefault((info, self.weight), {})
        t0 = time.perf_counter()
        try:
            d = ogy_design(info, w, periods=self.periods, radius=self.radius)
        except ValueError as exc:
            self.no_orbit[key] = str(exc)
            return None
        gkey = (d.orbit.omega, d.orbit.period, d.kind)
        if gkey not in self._lqr:
            self._lqr[gkey] = _lqr_gains(d.orbit, d.b_action, self.weight)
        if key not in self._seen:
            self._seen.add(key)
            self.design_seconds.append(time.perf_counter() - t0)
        return d

    def for_twin(self, env):
        """A copy reading ``env``'s state and plant (caller-given callables are kept)."""
        fn, self.plant_fn = self.plant_fn, None  # a closure over this env: not copied
        try:
            twin = super().for_twin(env)
        finally:
            self.plant_fn = fn
        twin.plant_fn = _plant_reader(env) if self._plant_from_env else fn
        return twin

    def describe(self):
        """Settings, what it reads, and the wall time of each design (s)."""
        return {**super().describe(), "design_seconds": [round(t, 3) for t in self.design_seconds]}


#: The classes of the privileged names, for ``agents.controllers.make_controller``.
CLASSES = {"ogy": ClassicOGY, "ogy-saturated": SaturatedOGY, "lqr": LQR, "oracle": PlantOracle}
