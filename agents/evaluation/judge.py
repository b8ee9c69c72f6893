"""The closed-loop judge: one episode of an agent, scored with a twin that it also drives.

:func:`run_episode` rolls one seeded episode and returns an :class:`Episode`;
:func:`agents.evaluate.evaluate` runs it over many seeds and aggregates.

**Closed loop.** The exponent that decides "regular" is that of the closed loop: right
after reset a twin *env* is forked (``copy.deepcopy``, so it shares the Δω stream
through its ``EnvState``), its 14-state is displaced by ``CLOSED_LOOP_D0`` along
(1, ..., 1)/√14, and the same agent (its ``for_twin`` copy, or a deep copy, for agents
with state: a controller's memory, a recurrent policy's LSTM state) acts on the twin's
own observations. After every step the separation of the closed-loop
state is measured in the 14 states, and the twin's closed-loop state (the 14 states, the
window of Poincaré points the observation is made of, and the last action) is
renormalised back to distance ``CLOSED_LOOP_D0`` along it (Benettin's method), its
observation recomputed from the renormalised window; ``closed_loop_lyapunov`` =
Σ log(d_k / d0) / Σ τ_k, τ in nondimensional time. It does not saturate: the separation
never exceeds one step's growth from d0. An episode is regular when it is < 0 (``regular_fraction``).

**Open loop** (as before this version): ``gear_env.analysis.finite_time_lyapunov``
follows a twin trajectory under the recorded Ω_k and Δξ_k (the agent's actions replayed
on it) from the state at the end of warm-up: ``open_loop_lyapunov`` and
``open_loop_regular_fraction``. For an agent whose action does not depend on the
observation both exponents agree; for a feedback law that holds an unstable orbit the
open-loop one is positive and the closed-loop one is not.

**Physical KPIs** per episode, from every RK4 step of the controlled periods (the
env's step core with ``record_kpis``): ``dte_rms`` (RMS of x13 about its mean, the
dynamic transmission error), ``contact_loss`` (fraction of time with |x13| <= b),
``backside_impacts`` (fraction with x13 < -b) and ``peak_mesh_force`` (max |k71 κ f(x13)
+ 2 (ξ71 + Δξ) x14|).

**Engineering KPIs** against no control, on the same seed (``agents.evaluation.kpis``): the
no-control episode of that seed has the same warm-up and the same Δω stream, so it is
the replay from the state at the end of warm-up at Ω_k = ω0_k + Δω_k with no added
damping (under ``noise="iid-step"``, where Ω changes every RK4 step, the env is instead
deep-copied right after reset and stepped with the neutral action). Both episodes are
replayed exactly with ``gear_env.dynamics.time_history`` under their Ω_k and Δξ_k, and
from the RK4 step-end samples of x13 over the controlled periods come ``dte_rms``,
``x13_1x`` and ``x13_2x`` (the amplitude of x13's Fourier component at 1x and 2x the
mesh frequency) and the paired changes ``dte_rms_change_pct`` (%) and
``x13_1x_change_db``, ``x13_2x_change_db`` (dB). Per episode under
``"per_episode_engineering"``; the means
over the episodes under ``"engineering"`` and as ``mean_<key>``.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from agents.evaluation import kpis

# Initial and renormalised closed-loop separation. The observation is float32 (relative
# resolution 6e-8, entries O(1) at scale 1/0.5 per half backlash), so a displacement of
# the analysis' 1e-8 would mostly not reach the agent and the closed loop would read as
# the open loop; 1e-5 moves the observed points by ~2e-5, 300 float32 quanta, and is
# still deep in the linear regime (tests/test_agents_evaluate.py: for constant actions
# the closed-loop exponent equals the open-loop one of finite_time_lyapunov at d0 1e-8
# to a few 1e-4).
CLOSED_LOOP_D0 = 1e-5


@dataclasses.dataclass(frozen=True)
class Episode:
    """One evaluated episode.

    Attributes:
        seed: Its reset seed.
        ret: Undiscounted return.
        length: Steps.
        closed_loop_lyapunov: Finite-time largest exponent of the closed loop (twin env,
            same agent on its own observations, Benettin renormalisation), per unit
            nondimensional time; NaN if the episode diverged.
        open_loop_lyapunov: The same for the recorded Ω_k and Δξ_k replayed on a twin
            trajectory (``finite_time_lyapunov``); NaN if it diverged.
        effort: Mean of ``info["effort"]``.
        dispersion: Mean of ``info["dispersion"]``.
        diverged: Whether the env terminated on divergence.
        kpis: ``dte_rms``, ``contact_loss``, ``backside_impacts``, ``peak_mesh_force``
            of the controlled periods (see the module docstring).
        x0: (14,) state at the end of warm-up.
        omegas: (P,) applied Ω_k.
        delta_xi: (P,) added damping per period.
        omega0: (P,) nominal ω0 per period.
        delta_omega: (P,) the noise Δω_k.
        actions: (steps, act_dim).
        params: The episode's ``ModelParams`` (``plant=`` draws included), which the
            open-loop replay and the plot integrate.
        engineering: ``agents.evaluation.kpis``' levels of the episode (``dte_rms``, ``x13_1x``,
            ``x13_2x``), those of the no-control episode of the same seed (``nc_``
            prefix) and the changes (``dte_rms_change_pct``, ``x13_1x_change_db``,
            ``x13_2x_change_db``); NaN where the episode diverged.
    """

    seed: int
    ret: float
    length: int
    closed_loop_lyapunov: float
    open_loop_lyapunov: float
    effort: float
    dispersion: float
    diverged: bool
    kpis: Mapping[str, float]
    x0: np.ndarray
    omegas: np.ndarray
    delta_xi: np.ndarray
    omega0: np.ndarray
    delta_omega: np.ndarray
    actions: np.ndarray
    params: Any = None
    engineering: Mapping[str, float] = dataclasses.field(default_factory=dict)

    @property
    def lyapunov(self) -> float:
        """The exponent that decides "regular": the closed-loop one."""
        return self.closed_loop_lyapunov

    @property
    def regular(self) -> bool:
        """The episode ended periodic: a finite closed-loop λ < 0 (``regular_fraction``)."""
        return math.isfinite(self.closed_loop_lyapunov) and self.closed_loop_lyapunov < 0.0


def _reset_agent(agent, seed: int, reset_info: Mapping[str, Any]) -> None:
    if hasattr(agent, "reset"):
        agent.reset(seed)
    if hasattr(agent, "on_reset"):
        agent.on_reset(reset_info)


class ClosedLoopTwin:
    """A twin env beside an episode, for the closed-loop finite-time exponent.

    Args:
        env: The evaluation env, just reset (its wrappers are copied too).
        agent: The agent; ``agent.for_twin(twin_env)`` acts on the twin (a controller
            bound to the twin, see ``agents.controllers.Controller.for_twin``;
            ``agents.evaluate.SB3Agent`` itself, or for a recurrent policy the same
            network with its own LSTM state), else the agent itself if it is a stateless
            torch policy (``torch_policy = True``), else a deep copy.
        d0: Separation (``CLOSED_LOOP_D0``).
    """

    def __init__(self, env, agent, d0: float = CLOSED_LOOP_D0):
        u = env.unwrapped
        self.env = copy.deepcopy(env)
        self.u = self.env.unwrapped
        self.u.record_kpis = False
        if hasattr(agent, "for_twin"):
            # rebinds agents that read their env; gives a stateful one its own state
            self.agent = agent.for_twin(self.env)
        elif getattr(agent, "torch_policy", False):
            self.agent = agent  # stateless between steps: the same policy acts on the twin
        else:
            self.agent = copy.deepcopy(agent)
        self.d0 = float(d0)
        s = self.u.get_state()
        s.x[0] += self.d0 / math.sqrt(s.x.shape[1])
        self.u.set_state(s)
        self.obs = s.obs[0].copy()
        self.cfg = u.config
        self.log_growth = 0.0
        self.tau = 0.0
        self.ok = True

    def _reobserve(self, s) -> None:
        """Recompute the twin's observation from its renormalised window (the env's own rule)."""
        from gear_env.envs.state import reobserve  # keeps `import agents` light: this loads numba

        reobserve(self.cfg, s)

    def step(self, action, main_state, main_tau: float) -> None:
        """Step the twin under ``action`` and renormalise it against ``main_state``."""
        _, _, terminated, _, _ = self.env.step(action)
        s = self.u.peek_state()  # edited in place below: get_state + set_state without copies
        # The distance is that of the 14 states; the window and the last action (the
        # rest of the closed-loop state) are renormalised by the same factor, so the
        # separation stays one tangent vector of the whole closed loop, and for an
        # action that ignores the observation the numbers are exactly the open loop's.
        diff = s.x[0] - main_state.x[0]
        dist = float(np.sqrt(np.dot(diff, diff)))
        if terminated or not math.isfinite(dist):
            self.ok = False
            return
        self.tau += main_tau
        if dist == 0.0:
            # Below float resolution: the twin merged with the main trajectory (a very
            # stable closed loop); restart the separation, counting a contraction to 0
            # as the smallest representable growth.
            self.log_growth += math.log(np.finfo(np.float64).tiny)
            s.x[0] = main_state.x[0] + self.d0 / math.sqrt(s.x.shape[1])
            s.win[0] = main_state.win[0]
            s.a[0] = main_state.a[0]
        else:
            self.log_growth += math.log(dist / self.d0)
            f = self.d0 / dist
            s.x[0] = main_state.x[0] + (s.x[0] - main_state.x[0]) * f
            s.win[0] = main_state.win[0] + (s.win[0] - main_state.win[0]) * f
            s.a[0] = main_state.a[0] + (s.a[0] - main_state.a[0]) * f
        self._reobserve(s)
        self.obs = s.obs[0].copy()

    @property
    def exponent(self) -> float:
        """Σ log(d_k / d0) / Σ τ_k (NaN if the twin diverged or no step was made)."""
        if not self.ok or self.tau <= 0.0:
            return math.nan
        return self.log_growth / self.tau


def _predict_pair(agent, twin_agent, obs, twin_obs, deterministic):
    """Actions of the agent and its twin; a stochastic policy draws the same noise."""
    if deterministic or not getattr(agent, "torch_policy", False):
        a, _ = agent.predict(obs, deterministic=deterministic)
        b, _ = twin_agent.predict(twin_obs, deterministic=deterministic)
        return a, b
    import torch  # optional (the `train` extra): torch loads only when a model is trained or loaded

    rng = torch.get_rng_state()
    a, _ = agent.predict(obs, deterministic=False)
    after = torch.get_rng_state()
    torch.set_rng_state(rng)
    b, _ = twin_agent.predict(twin_obs, deterministic=False)
    torch.set_rng_state(after)
    return a, b


def run_episode(agent, env, seed: int, *, deterministic: bool = True) -> Episode:
    """Roll one episode of ``agent`` in ``env`` from ``reset(seed=seed)`` and score it."""
    # keeps `import agents` light: this loads numba
    from gear_env.analysis.lyapunov import finite_time_lyapunov

    u = env.unwrapped
    u.record_kpis = True
    obs, info = env.reset(seed=seed)
    params = u.episode_params
    # The no-control episode of this seed (same Δω stream) for the engineering KPIs: under
    # noise="iid-step" a twin env stepped with the neutral action (the Ω of each RK4 step
    # is not ω0 + a recorded Δω); otherwise the replay at Ω_k = ω0_k + Δω_k.
    reference = copy.deepcopy(env) if u.config.noise == "iid-step" else None
    _reset_agent(agent, seed, info)
    twin = ClosedLoopTwin(env, agent)
    x0 = np.array(info["state"], dtype=np.float64)
    ret, length, diverged = 0.0, 0, False
    omegas, dxis, om0, dom, efforts, disps, actions = [], [], [], [], [], [], []
    step_omegas = []  # noise="iid-step": the Ω of every RK4 step, for the KPI replay
    step_deltas = []  # Δω_k of every period (info holds only the last one of a step)
    ppstep = int(u.periods_per_step)
    try:
        while True:
            action, twin_action = _predict_pair(agent, twin.agent, obs, twin.obs,
                                                deterministic)
            obs, reward, terminated, truncated, info = env.step(action)
            ret += float(reward)
            length += 1
            mf = np.asarray(info["mesh_frequencies"], dtype=np.float64).reshape(-1)
            main_state = u.peek_state()  # read before the next step; what is kept is copied
            step_omegas.append(main_state.omegas_step[0].copy())
            step_deltas.append(main_state.delta[0].copy())
            if twin.ok and not terminated:
                twin.step(twin_action, main_state, float(np.sum(2.0 * np.pi / mf)))
            actions.append(np.asarray(action, dtype=np.float64).reshape(-1))
            omegas.append(mf)
            dxis.append(np.broadcast_to(np.asarray(info["delta_xi"], dtype=np.float64)
                                        .reshape(-1), (ppstep,)))
            om0.append(np.broadcast_to(np.asarray(info["omega0"], dtype=np.float64)
                                       .reshape(-1), (ppstep,)))
            dom.append(np.asarray(info["delta_omega"], dtype=np.float64).reshape(-1))
            efforts.append(float(info["effort"]))
            disps.append(float(info["dispersion"]))
            if terminated or truncated:
                diverged = bool(info.get("diverged", False))
                break
        kpis = u.kpis()
    finally:
        u.record_kpis = False
    om = np.concatenate(omegas)
    dxi = np.concatenate(dxis)
    if diverged:
        lam_open = lam_closed = math.nan
    else:
        # The episode's own model: under ``plant=`` the drawn μ, ξ, f_at and stiffness.
        lam_open = finite_time_lyapunov(
            x0, om, params=params, steps_per_period=int(u.steps_per_period),
            delta_xi=dxi if np.any(dxi > 0) else None,
        )
        lam_closed = twin.exponent
    free = np.concatenate(om0) + np.concatenate(step_deltas)  # Ω_k without the agent
    engineering = _engineering(reference, free, x0, om, dxi, step_omegas, params, diverged,
                               int(u.steps_per_period))
    return Episode(
        seed=seed, ret=ret, length=length, closed_loop_lyapunov=float(lam_closed),
        open_loop_lyapunov=float(lam_open), effort=float(np.mean(efforts)),
        dispersion=float(np.mean(disps)), diverged=diverged, kpis=kpis, x0=x0, omegas=om,
        delta_xi=dxi, omega0=np.concatenate(om0), delta_omega=np.concatenate(dom),
        actions=np.array(actions), params=params, engineering=engineering,
    )


def _replay_levels(x0, om, dxi, step_omegas, params, n):
    """``agents.evaluation.kpis.x13_levels`` of an exact replay of recorded periods."""
    if step_omegas and step_omegas[0].shape[-1] > 0:  # noise="iid-step"
        om = np.concatenate(step_omegas)
    x13, h = kpis.replay_x13(x0, om, dxi, params, n)
    return kpis.x13_levels(x13, h, n)


def _engineering(reference, free, x0, om, dxi, step_omegas, params, diverged,
                 n) -> dict[str, float]:
    """The episode's engineering KPIs against the no-control episode of the same seed.

    That episode is the replay at ``free`` (Ω_k = ω0_k + Δω_k, no added damping: the env's
    Ω without the agent, bit for bit as the env adds them), or, if ``reference`` is given
    (noise="iid-step"), the env deep-copied right after reset and stepped with the
    neutral action to its end.
    """
    nan = dict.fromkeys(kpis.LEVEL_KEYS, math.nan)
    mine = nan if diverged else _replay_levels(x0, om, dxi, step_omegas, params, n)
    if reference is None:
        ref = _replay_levels(x0, free, np.zeros_like(free), [], params, n)
        return {**mine, **{f"nc_{k}": x for k, x in ref.items()}, **kpis.changes(mine, ref)}
    ru = reference.unwrapped
    ru.record_kpis = False
    neutral = ru.config.neutral_action().astype(np.float32)
    r_om, r_dxi, r_steps = [], [], []
    r_diverged = False
    while True:
        _, _, terminated, truncated, info = reference.step(neutral)
        s = ru.peek_state()  # read before the next step; what is kept is copied
        r_om.append(s.omegas[0].copy())
        r_dxi.append(np.broadcast_to(s.dxi[0], s.omegas[0].shape))
        r_steps.append(s.omegas_step[0].copy())
        if terminated or truncated:
            r_diverged = bool(info.get("diverged", False))
            break
    ref = nan if r_diverged else _replay_levels(x0, np.concatenate(r_om),
                                                np.concatenate(r_dxi), r_steps, params, n)
    return {**mine, **{f"nc_{k}": x for k, x in ref.items()}, **kpis.changes(mine, ref)}
