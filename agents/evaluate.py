"""One evaluation protocol for trained models and classical controllers alike.

    python -m agents.evaluate --agent {no-control,random,static-detuning,max-damping,
        delayed-feedback,ogy,constant:A,sb3:DIR} --env gear_env/HelicalGear-v0
        [--env-kwargs omega0=1.2 variance=0.00522 ...] --episodes N --seed S [--json]
        [--plot out.png]

Episode i is ``env.reset(seed=S + i)``, so an evaluation is deterministic for its seed;
the default seed (``agents._common.HELD_OUT_SEED``) is far from every training seed.

**Closed loop.** The exponent that decides "regular" is that of the closed loop: right
after reset a twin *env* is forked (``copy.deepcopy``, so it shares the Δω stream
through its ``EnvState``), its 14-state is displaced by ``CLOSED_LOOP_D0`` along
(1, ..., 1)/√14, and the same agent (a deep copy of it, for agents with state) acts
on the twin's own observations. After every step the separation of the closed-loop
state is measured in the 14 states, and the twin's closed-loop state (the 14 states, the
window of Poincaré points the observation is made of, and the last action) is
renormalised back to distance ``CLOSED_LOOP_D0`` along it (Benettin's method), its
observation recomputed from the renormalised window; ``closed_loop_lyapunov`` = Σ log(d_k / d0) / Σ τ_k, τ in
nondimensional time. It does not saturate: the separation never exceeds one step's
growth from d0. An episode is regular when it is < 0 (``regular_fraction``).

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

With ``--json`` the last line of stdout is one JSON object::

    {"mean_return", "std_return", "regular_fraction", "mean_lyapunov",
     "open_loop_regular_fraction", "mean_open_loop_lyapunov", "mean_effort",
     "mean_dispersion", "mean_dte_rms", "mean_contact_loss", "mean_backside_impacts",
     "mean_peak_mesh_force", "episodes", ...}

``mean_lyapunov`` is the mean closed-loop exponent; ``mean_effort`` the mean of the
env's ``info["effort"]`` over all steps, ``mean_dispersion`` that of
``info["dispersion"]``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import pickle
import re
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from agents._common import DEFAULT_ENV_ID, HELD_OUT_SEED, make_env, parse_env_kwargs
from agents.ceilings import PRIVILEGED_NAMES
from agents.controllers import CONTROLLER_NAMES, EnvInfo, make_controller
from gear_env import _validate as v
from gear_env.analysis.plotting import pyplot, save_figure

# Env keywords that define a model's observation and action; an ``sb3:DIR`` agent is
# evaluated with its training values of these unless ``--env-kwargs`` says otherwise.
MODEL_KEYS = ("control", "history", "periods_per_step", "steps_per_period", "max_detuning",
              "max_damping", "dispersion_window")

JSON_KEYS = (
    "mean_return",
    "std_return",
    "regular_fraction",
    "mean_lyapunov",
    "open_loop_regular_fraction",
    "mean_open_loop_lyapunov",
    "mean_effort",
    "mean_dispersion",
    "mean_dte_rms",
    "mean_contact_loss",
    "mean_backside_impacts",
    "mean_peak_mesh_force",
    "episodes",
)
KPI_KEYS = ("dte_rms", "contact_loss", "backside_impacts", "peak_mesh_force")
# Initial and renormalised closed-loop separation. The observation is float32 (relative
# resolution 6e-8, entries O(1) at scale 1/0.5 per half backlash), so a displacement of
# the analysis' 1e-8 would mostly not reach the agent and the closed loop would read as
# the open loop; 1e-5 moves the observed points by ~2e-5, 300 float32 quanta, and is
# still deep in the linear regime (tests/test_agents_evaluate.py: for constant actions
# the closed-loop exponent equals the open-loop one of finite_time_lyapunov at d0 1e-8
# to a few 1e-4).
CLOSED_LOOP_D0 = 1e-5


class SB3Agent:
    """A trained SB3 model from a ``train.py`` directory, with its VecNormalize statistics.

    ``predict`` normalises the observation the way the training env did (when
    ``vecnormalize.pkl`` exists) and calls the model's ``predict``.

    Args:
        path: A run directory (``model.zip``, optional ``vecnormalize.pkl``,
            ``config.yml``), its ``best/`` subdirectory, or a model zip.
    """

    name = "sb3"

    def __init__(self, path: str | os.PathLike):
        import yaml

        from agents.training import algo_class

        p = Path(path)
        zip_path = p if p.suffix == ".zip" else p / "model.zip"
        if not zip_path.is_file():
            best = p / "best" / "best_model.zip"
            zip_path = best if best.is_file() else zip_path
        if not zip_path.is_file():
            raise ValueError(f"`--agent sb3:DIR` needs DIR/model.zip, got {str(path)!r}.")
        run_dir = zip_path.parent  # DIR, DIR/best or DIR/checkpoints
        cfg_file = run_dir / "config.yml"
        if not cfg_file.is_file() and (run_dir.parent / "config.yml").is_file():
            cfg_file = run_dir.parent / "config.yml"
        self.config: dict[str, Any] = {}
        if cfg_file.is_file():
            with open(cfg_file) as fh:
                self.config = yaml.safe_load(fh) or {}
        algo = self.config.get("algo")
        if algo is None:
            raise ValueError(f"`--agent sb3:DIR` needs DIR/config.yml (from train.py), got {str(path)!r}.")
        self.model = algo_class(algo).load(str(zip_path), device="cpu")
        self.obs_norm = None
        vn = run_dir / "vecnormalize.pkl"
        m = re.fullmatch(r"model_(\d+)_steps\.zip", zip_path.name)
        if m:  # a CheckpointCallback checkpoint: its own statistics
            vn = zip_path.parent / f"model_vecnormalize_{m.group(1)}_steps.pkl"
        if vn.is_file():
            with open(vn, "rb") as fh:
                self.obs_norm = pickle.load(fh)  # VecNormalize without its venv
        self.path = zip_path
        self.name = f"sb3:{algo}"

    def reset(self, seed: int | None = None) -> None:
        """Nothing to reset: the policy is deterministic given the observation."""

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        """SB3's protocol, on raw env observations."""
        obs = np.asarray(observation, dtype=np.float32)
        if self.obs_norm is not None and self.obs_norm.norm_obs:
            obs = self.obs_norm.normalize_obs(obs)
        return self.model.predict(obs, state=state, episode_start=episode_start,
                                  deterministic=deterministic)

    def describe(self) -> dict[str, Any]:
        """Settings for the results page."""
        return {"name": self.name, "path": str(self.path)}


def parse_agent(spec: str, env, **options):
    """Build the agent named by ``--agent`` for ``env``.

    Args:
        spec: A controller name, ``constant:A[,B]`` or ``sb3:DIR``.
        env: The evaluation env (its layout configures the controllers).
        **options: Controller options (``gain``, ``delay``, ``seed``).

    Returns:
        An object with SB3's ``predict`` protocol.
    """
    spec = str(spec)
    if spec.startswith("sb3:"):
        return SB3Agent(spec[4:])
    info = EnvInfo.from_env(env)
    if spec.startswith("constant:"):
        try:
            action = [float(s) for s in spec[len("constant:"):].split(",")]
        except ValueError:
            raise ValueError(f"`--agent` constant:A needs numbers, got {spec!r}.") from None
        return make_controller("constant", info, action=action)
    if spec not in CONTROLLER_NAMES or spec == "constant":
        names = ", ".join(n for n in CONTROLLER_NAMES if n != "constant")
        raise ValueError(f"`--agent` must be one of {names}, constant:A or sb3:DIR, got {spec!r}.")
    if spec in PRIVILEGED_NAMES:  # model-based: read the env's 14-state (agents.ceilings)
        return make_controller(spec, info, env=env)
    allowed = {"random": ("seed",), "delayed-feedback": ("gain", "delay")}.get(spec, ())
    return make_controller(spec, info, **{k: x for k, x in options.items() if k in allowed})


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

    @property
    def lyapunov(self) -> float:
        """The exponent that decides "regular": the closed-loop one."""
        return self.closed_loop_lyapunov


def _mean_finite(values) -> float | None:
    arr = np.array([x for x in values if x is not None], dtype=np.float64)
    arr = arr[np.isfinite(arr)]
    return float(arr.mean()) if arr.size else None


@dataclasses.dataclass(frozen=True)
class EvaluationResult:
    """Scores of one agent over ``episodes`` seeded episodes.

    Attributes:
        mean_return: Mean undiscounted return.
        std_return: Its standard deviation (population).
        regular_fraction: Fraction of episodes with closed-loop λ < 0.
        mean_lyapunov: Mean closed-loop λ over the episodes that did not diverge (None
            if all did).
        open_loop_regular_fraction: Fraction with open-loop λ < 0 (the replayed
            actions; the protocol before the closed loop).
        mean_open_loop_lyapunov: Mean open-loop λ.
        mean_effort: Mean of the env's effort term over all steps.
        mean_dispersion: Mean of the env's dispersion over all steps.
        mean_kpis: Means over the episodes of the physical KPIs (None if none finite).
        episodes: Number of episodes.
        seed: Seed of the first episode.
        agent: The agent's description.
        per_episode: The episodes.
    """

    mean_return: float
    std_return: float
    regular_fraction: float
    mean_lyapunov: float | None
    open_loop_regular_fraction: float
    mean_open_loop_lyapunov: float | None
    mean_effort: float
    mean_dispersion: float
    mean_kpis: Mapping[str, float | None]
    episodes: int
    seed: int
    agent: Mapping[str, Any]
    per_episode: tuple[Episode, ...] = dataclasses.field(repr=False)

    def to_dict(self) -> dict[str, Any]:
        """The JSON summary (``JSON_KEYS`` first, then seed, agent and per-episode λ)."""

        def finite(x):
            return None if x is None or not math.isfinite(x) else float(x)

        out = {
            "mean_return": self.mean_return,
            "std_return": self.std_return,
            "regular_fraction": self.regular_fraction,
            "mean_lyapunov": self.mean_lyapunov,
            "open_loop_regular_fraction": self.open_loop_regular_fraction,
            "mean_open_loop_lyapunov": self.mean_open_loop_lyapunov,
            "mean_effort": self.mean_effort,
            "mean_dispersion": self.mean_dispersion,
        }
        for key in KPI_KEYS:
            out[f"mean_{key}"] = self.mean_kpis[key]
        out.update({
            "episodes": self.episodes,
            "seed": self.seed,
            "agent": dict(self.agent),
            "lyapunov": [finite(e.closed_loop_lyapunov) for e in self.per_episode],
            "closed_loop_lyapunov": [finite(e.closed_loop_lyapunov) for e in self.per_episode],
            "open_loop_lyapunov": [finite(e.open_loop_lyapunov) for e in self.per_episode],
            "diverged": sum(e.diverged for e in self.per_episode),
        })
        return out


def _reset_agent(agent, seed: int, reset_info: Mapping[str, Any]) -> None:
    if hasattr(agent, "reset"):
        agent.reset(seed)
    if hasattr(agent, "on_reset"):
        agent.on_reset(reset_info)


class ClosedLoopTwin:
    """A twin env beside an episode, for the closed-loop finite-time exponent.

    Args:
        env: The evaluation env, just reset (its wrappers are copied too).
        agent: The agent; ``agent.for_twin(twin_env)`` (a controller bound to the twin,
            see ``agents.controllers.Controller.for_twin``) or a deep copy acts on the
            twin, unless it is stateless (``SB3Agent``).
        d0: Separation (``CLOSED_LOOP_D0``).
    """

    def __init__(self, env, agent, d0: float = CLOSED_LOOP_D0):
        import copy

        u = env.unwrapped
        self.env = copy.deepcopy(env)
        self.u = self.env.unwrapped
        self.u.record_kpis = False
        if isinstance(agent, SB3Agent):
            self.agent = agent  # stateless between steps: the same policy acts on the twin
        elif hasattr(agent, "for_twin"):
            self.agent = agent.for_twin(self.env)  # rebinds agents that read their env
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

    def step(self, action, main_state, main_tau: float) -> None:
        """Step the twin under ``action`` and renormalise it against ``main_state``."""
        from gear_env.envs import _common as cm

        _, _, terminated, _, _ = self.env.step(action)
        s = self.u.get_state()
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
        cm.reobserve(self.cfg, s)
        self.u.set_state(s)
        self.obs = s.obs[0].copy()

    @property
    def exponent(self) -> float:
        """Σ log(d_k / d0) / Σ τ_k (NaN if the twin diverged or no step was made)."""
        if not self.ok or self.tau <= 0.0:
            return math.nan
        return self.log_growth / self.tau


def _predict_pair(agent, twin_agent, obs, twin_obs, deterministic):
    """Actions of the agent and its twin; a stochastic policy draws the same noise."""
    if deterministic or not isinstance(agent, SB3Agent):
        a, _ = agent.predict(obs, deterministic=deterministic)
        b, _ = twin_agent.predict(twin_obs, deterministic=deterministic)
        return a, b
    import torch

    rng = torch.get_rng_state()
    a, _ = agent.predict(obs, deterministic=False)
    after = torch.get_rng_state()
    torch.set_rng_state(rng)
    b, _ = twin_agent.predict(twin_obs, deterministic=False)
    torch.set_rng_state(after)
    return a, b


def run_episode(agent, env, seed: int, *, deterministic: bool = True) -> Episode:
    """Roll one episode of ``agent`` in ``env`` from ``reset(seed=seed)`` and score it."""
    from gear_env.analysis.lyapunov import finite_time_lyapunov

    u = env.unwrapped
    u.record_kpis = True
    obs, info = env.reset(seed=seed)
    params = u.episode_params
    _reset_agent(agent, seed, info)
    twin = ClosedLoopTwin(env, agent)
    x0 = np.array(info["state"], dtype=np.float64)
    ret, length, diverged = 0.0, 0, False
    omegas, dxis, om0, dom, efforts, disps, actions = [], [], [], [], [], [], []
    ppstep = int(u.periods_per_step)
    try:
        while True:
            action, twin_action = _predict_pair(agent, twin.agent, obs, twin.obs,
                                                deterministic)
            obs, reward, terminated, truncated, info = env.step(action)
            ret += float(reward)
            length += 1
            mf = np.asarray(info["mesh_frequencies"], dtype=np.float64).reshape(-1)
            if twin.ok and not terminated:
                twin.step(twin_action, u.get_state(), float(np.sum(2.0 * np.pi / mf)))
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
    return Episode(
        seed=seed, ret=ret, length=length, closed_loop_lyapunov=float(lam_closed),
        open_loop_lyapunov=float(lam_open), effort=float(np.mean(efforts)),
        dispersion=float(np.mean(disps)), diverged=diverged, kpis=kpis, x0=x0, omegas=om,
        delta_xi=dxi, omega0=np.concatenate(om0), delta_omega=np.concatenate(dom),
        actions=np.array(actions), params=params,
    )


def evaluate(
    agent,
    *,
    env=None,
    env_id: str = DEFAULT_ENV_ID,
    env_kwargs: Mapping[str, Any] | None = None,
    episodes: int = 10,
    seed: int = HELD_OUT_SEED,
    deterministic: bool = True,
    progress: bool = False,
) -> EvaluationResult:
    """Score ``agent`` over ``episodes`` seeded episodes, in the closed loop.

    ``evaluate(agent; env=None, env_id, env_kwargs, episodes=10, seed=HELD_OUT_SEED)
    -> EvaluationResult``

    Args:
        agent: Anything with SB3's ``predict``; a controller name or ``sb3:DIR`` string
            is built with :func:`parse_agent`.
        env: An env to use; built from ``env_id`` and ``env_kwargs`` if None. It must
            be a gear env (``env.unwrapped`` with ``get_state``/``set_state``).
        env_id: Gymnasium id.
        env_kwargs: Env keywords.
        episodes: Number of episodes; episode i uses seed ``seed + i``.
        seed: First seed (held out from training by default).
        deterministic: Passed to ``predict``.
        progress: Show a tqdm bar.

    Returns:
        The :class:`EvaluationResult`.
    """
    episodes = v.integer_at_least("episodes", episodes, 1)
    seed = v.integer_at_least("seed", seed, 0)
    own_env = env is None
    if own_env:
        env = make_env(env_id, env_kwargs)
    if isinstance(agent, str):
        agent = parse_agent(agent, env)
    from tqdm.auto import tqdm

    eps = []
    for i in tqdm(range(episodes), desc="evaluate", disable=not progress, leave=False):
        eps.append(run_episode(agent, env, seed + i, deterministic=deterministic))
    if own_env:
        env.close()
    rets = np.array([e.ret for e in eps])
    closed = [e.closed_loop_lyapunov for e in eps]
    opened = [e.open_loop_lyapunov for e in eps]
    describe = agent.describe() if hasattr(agent, "describe") else {"name": type(agent).__name__}
    return EvaluationResult(
        mean_return=float(rets.mean()),
        std_return=float(rets.std()),
        regular_fraction=float(np.mean([math.isfinite(x) and x < 0.0 for x in closed])),
        mean_lyapunov=_mean_finite(closed),
        open_loop_regular_fraction=float(np.mean([math.isfinite(x) and x < 0.0
                                                  for x in opened])),
        mean_open_loop_lyapunov=_mean_finite(opened),
        mean_effort=float(np.mean([e.effort for e in eps])),
        mean_dispersion=float(np.mean([e.dispersion for e in eps])),
        mean_kpis={k: _mean_finite([e.kpis[k] for e in eps]) for k in KPI_KEYS},
        episodes=episodes,
        seed=seed,
        agent=describe,
        per_episode=tuple(eps),
    )


def _episode_history(x0, omegas, delta_xi, params, steps_per_period):
    """Dense x13 history and Poincaré points over the recorded periods (kernel calls)."""
    from gear_env import dynamics as dyn

    n = int(steps_per_period)
    x = np.array(x0, dtype=np.float64)
    taus, xs, pts = [], [], []
    t0 = 0.0
    # Δξ may change every period, so the history is built period by period.
    for k in range(omegas.shape[0]):
        p = params.replace(delta_xi=float(delta_xi[k])) if delta_xi[k] else params
        tau, X = dyn.time_history(x, omegas[k:k + 1], params=p, steps_per_period=n)
        taus.append(tau[:-1] + t0)
        xs.append(X[:-1, dyn.X13])
        t0 += tau[-1]
        x = X[-1].copy()
        pts.append(x[[dyn.X13, dyn.X14]])
    return np.concatenate(taus), np.concatenate(xs), np.array(pts)


def plot_episode(episode: Episode, params, steps_per_period: int, path, *, title: str = ""):
    """Figure: Poincaré points and x13 with and without the agent, from the same noise.

    The uncontrolled twin starts from the same warm-up state and sees the same Δω_k
    around the nominal ω0, without the agent's detuning or damping.

    Args:
        episode: A recorded :class:`Episode`.
        params: The env's ``ModelParams``.
        steps_per_period: RK4 steps per period.
        path: Output PNG.
        title: Figure title.

    Returns:
        The path written.
    """
    plt = pyplot()

    free_om = episode.omega0 + episode.delta_omega
    zero = np.zeros_like(free_om)
    t_c, x_c, p_c = _episode_history(episode.x0, episode.omegas, episode.delta_xi, params,
                                     steps_per_period)
    t_f, x_f, p_f = _episode_history(episode.x0, free_om, zero, params, steps_per_period)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    ax = axes[0]
    ax.plot(p_f[:, 0], p_f[:, 1], ".", ms=3, color="tab:red", alpha=0.6, label="without agent")
    ax.plot(p_c[:, 0], p_c[:, 1], ".", ms=4, color="tab:blue", label="with agent")
    ax.set_xlabel("x13 (Poincaré, θ ≡ 0)")
    ax.set_ylabel("x14")
    ax.legend(loc="best", fontsize=8)
    ax.set_title("Poincaré points")
    ax = axes[1]
    last = min(40, episode.omegas.shape[0]) * int(steps_per_period)
    ax.plot(t_f[-last:], x_f[-last:], color="tab:red", lw=0.8, alpha=0.7, label="without agent")
    ax.plot(t_c[-last:], x_c[-last:], color="tab:blue", lw=0.8, label="with agent")
    ax.set_xlabel("τ")
    ax.set_ylabel("x13")
    ax.set_title("x13, last 40 mesh periods")
    ax.legend(loc="best", fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path, 90, make_parent=True)


def build_parser():
    """The ``python -m agents.evaluate`` argument parser."""
    import argparse

    names = ", ".join(n for n in CONTROLLER_NAMES if n != "constant")
    p = argparse.ArgumentParser(
        prog="python -m agents.evaluate",
        description="Score a trained SB3 model or a classical controller on "
        "gear_env/HelicalGear-v0 over seeded, held-out episodes.",
    )
    p.add_argument("--agent", required=True, help=f"{names}, constant:A[,B] or sb3:DIR")
    p.add_argument("--env", default=DEFAULT_ENV_ID, help="Gymnasium env id")
    p.add_argument("--env-kwargs", nargs="*", default=[], metavar="KEY=VALUE",
                   help="env keywords, e.g. omega0=1.2 variance=0.00522 control=damping")
    p.add_argument("--episodes", type=int, default=10, help="episodes (default 10)")
    p.add_argument("--seed", type=int, default=None,
                   help=f"first episode seed (default: a suite id's eval_seed, else "
                        f"{HELD_OUT_SEED}; held out from training)")
    p.add_argument("--gain", type=float, default=None, help="delayed-feedback gain K")
    p.add_argument("--delay", type=int, default=None, help="delayed-feedback delay p")
    p.add_argument("--stochastic", action="store_true",
                   help="sample SB3 actions instead of the deterministic policy")
    p.add_argument("--json", action="store_true",
                   help="print the summary as one JSON object on the last line")
    p.add_argument("--plot", default=None, metavar="OUT.png",
                   help="figure of the first episode with and without the agent")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m agents.evaluate``."""
    args = build_parser().parse_args(argv)
    try:
        from agents._common import check_env_id

        check_env_id(args.env)
        env_kwargs = parse_env_kwargs(args.env_kwargs)
        if str(args.agent).startswith("sb3:"):
            # The model only makes sense on the observation and action it was trained on.
            trained = SB3Agent(args.agent[4:]).config.get("env_kwargs") or {}
            env_kwargs = {**{k: x for k, x in trained.items() if k in MODEL_KEYS}, **env_kwargs}
        episodes = v.integer_at_least("--episodes", args.episodes, 1)
        from gear_env import suite

        if args.seed is None:
            is_suite = args.env in {x.id for x in suite.SPLITS}
            args.seed = suite.get(args.env).eval_seed if is_suite else HELD_OUT_SEED
        seed = v.integer_at_least("--seed", args.seed, 0)
        env = make_env(args.env, env_kwargs)
        options = {k: getattr(args, k) for k in ("gain", "delay") if getattr(args, k) is not None}
        agent = parse_agent(args.agent, env, **options)
        result = evaluate(agent, env=env, episodes=episodes, seed=seed,
                          deterministic=not args.stochastic,
                          progress=not args.no_progress and sys.stderr.isatty())
        if args.plot:
            u = env.unwrapped
            ep0 = result.per_episode[0]
            plot_episode(ep0, ep0.params or u.params, u.steps_per_period, args.plot,
                         title=f"{args.agent} at {env_kwargs or 'env defaults'}, seed {seed}")
    except ValueError as exc:
        print(f"agents.evaluate: error: {exc}", file=sys.stderr)
        return 2
    summary = result.to_dict()
    if args.env in {x.id for x in suite.SPLITS} and not env_kwargs:
        # A suite id as registered: its score against the published references.
        summary["normalized_score"] = suite.normalized_score(args.env, result.regular_fraction)
    if args.plot:
        print(f"figure: {args.plot}")
    if args.json:
        print(json.dumps(summary))
    else:
        for key in (*JSON_KEYS, "normalized_score"):
            if key in summary:
                print(f"{key:>26}: {summary[key]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
