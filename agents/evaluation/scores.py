"""The many-seed score of one agent: ``evaluate`` → ``EvaluationResult``.

``evaluate(agent, env=..., episodes=N, seed=S)`` runs the closed-loop judge
(:func:`agents.evaluation.judge.run_episode`) on episodes ``env.reset(seed=S + i)``, so
an evaluation is deterministic for its seed; the default seed
(``agents.envs.HELD_OUT_SEED``) is far from every training seed.

The agent is anything that maps an observation to an action:

- an object with SB3's ``predict(obs, state=None, episode_start=None,
  deterministic=True) -> (action, state)``: a classical controller
  (``agents.controllers``), an SB3 model or ``agents.evaluate.SB3Agent``;
- a plain callable ``obs -> action`` (a CleanRL or TorchRL network wrapped in a
  function, a hand-written law), wrapped in :class:`CallablePolicy`. It must be a pure
  function of the observation: the judge's twin calls the same function on its own
  observations.

Agents named by a string (``"no-control"``, ``"sb3:DIR"``) are built one layer up, by
``agents.evaluate.parse_agent``, which knows every controller and loads SB3 models.

``EvaluationResult.to_dict()`` is the JSON summary (``python -m agents.evaluate --json``)::

    {"mean_return", "std_return", "regular_fraction", "mean_lyapunov",
     "open_loop_regular_fraction", "mean_open_loop_lyapunov", "mean_effort",
     "mean_dispersion", "mean_dte_rms", "mean_contact_loss", "mean_backside_impacts",
     "mean_peak_mesh_force", "mean_dte_rms_change_pct", "mean_x13_1x_change_db",
     "mean_x13_2x_change_db", "episodes", ...}

``mean_lyapunov`` is the mean closed-loop exponent; ``mean_effort`` the mean of the
env's ``info["effort"]`` over all steps, ``mean_dispersion`` that of
``info["dispersion"]``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from agents.envs import DEFAULT_ENV_ID, HELD_OUT_SEED, make_env
from agents.evaluation.judge import Episode, run_episode
from gear_env import _validate as v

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
    "mean_dte_rms_change_pct",
    "mean_x13_1x_change_db",
    "mean_x13_2x_change_db",
    "episodes",
)
KPI_KEYS = ("dte_rms", "contact_loss", "backside_impacts", "peak_mesh_force")
# The engineering KPIs against no control on the same seed (agents.evaluation.kpis): the paired
# changes are top-level JSON keys (mean_<key>); all of them are under "engineering".
ENGINEERING_KEYS = ("dte_rms_change_pct", "x13_1x_change_db", "x13_2x_change_db")
ENGINEERING_ALL = (*ENGINEERING_KEYS, "dte_rms", "x13_1x", "x13_2x", "nc_dte_rms",
                   "nc_x13_1x", "nc_x13_2x")


class CallablePolicy:
    """A plain callable ``obs -> action`` with SB3's ``predict`` protocol.

    Reads: whatever the callable reads; given only the observation, the observation.

    Args:
        fn: Maps one observation (obs_dim,) to one action (action_dim,), array-like
            (e.g. ``lambda obs: net(torch.as_tensor(obs)).detach().numpy()``). It must
            be a pure function of the observation (the closed-loop twin calls it too);
            ``deterministic`` is not passed to it.
        name: The name on the results page (default: the callable's ``__name__``).
    """

    reads = "observation"

    def __init__(self, fn: Callable[[np.ndarray], Any], *, name: str | None = None):
        if not callable(fn):
            raise ValueError(f"`fn` must be a callable from observation to action, got "
                             f"{type(fn).__name__}.")
        self.fn = fn
        self.name = str(name) if name is not None else getattr(fn, "__name__", type(fn).__name__)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        """``(fn(observation), None)``; a batch (n, obs_dim) is mapped row by row."""
        obs = np.asarray(observation)
        if obs.ndim == 1:
            return np.asarray(self.fn(obs)), None
        return np.stack([np.asarray(self.fn(o)) for o in obs]), None

    def for_twin(self, env) -> CallablePolicy:
        """The twin's agent: the same pure function."""
        return self

    def describe(self) -> dict[str, Any]:
        """Settings for the results page."""
        return {"name": self.name, "kind": "callable"}


def as_agent(agent):
    """``agent`` if it has SB3's ``predict``, a :class:`CallablePolicy` if it is a callable.

    Raises:
        ValueError: For anything else (a string names an agent for
            ``agents.evaluate.parse_agent``).
    """
    if hasattr(agent, "predict"):
        return agent
    if isinstance(agent, str):
        raise ValueError(f"`agent` must be an object with predict or a callable from "
                         f"observation to action, got the name {agent!r}; build named agents "
                         f"with agents.evaluate.parse_agent(name, env).")
    if callable(agent):
        return CallablePolicy(agent)
    raise ValueError(f"`agent` must be an object with predict or a callable from observation "
                     f"to action, got {type(agent).__name__}.")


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
        mean_engineering: Means over the episodes of the per-episode engineering KPIs
            (``agents.evaluation.kpis``: levels, no-control levels and the paired changes in % and
            dB; None if none finite).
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
    mean_engineering: Mapping[str, float | None]
    episodes: int
    seed: int
    agent: Mapping[str, Any]
    per_episode: tuple[Episode, ...] = dataclasses.field(repr=False)

    def to_dict(self) -> dict[str, Any]:
        """The JSON summary (``JSON_KEYS`` first, then seed, agent and per-episode λ)."""

        def finite(x):
            return None if x is None or not math.isfinite(x) else float(x)

        # Every float is finite or None: the summary is strict JSON even after a divergence.
        out = {key: finite(getattr(self, key)) for key in (
            "mean_return", "std_return", "regular_fraction", "mean_lyapunov",
            "open_loop_regular_fraction", "mean_open_loop_lyapunov", "mean_effort",
            "mean_dispersion")}
        for key in KPI_KEYS:
            out[f"mean_{key}"] = finite(self.mean_kpis[key])
        for key in ENGINEERING_KEYS:
            out[f"mean_{key}"] = finite(self.mean_engineering[key])
        out.update({
            "episodes": self.episodes,
            "seed": self.seed,
            "agent": dict(self.agent),
            "lyapunov": [finite(e.closed_loop_lyapunov) for e in self.per_episode],
            "closed_loop_lyapunov": [finite(e.closed_loop_lyapunov) for e in self.per_episode],
            "open_loop_lyapunov": [finite(e.open_loop_lyapunov) for e in self.per_episode],
            "diverged": sum(e.diverged for e in self.per_episode),
            "engineering": {k: finite(self.mean_engineering[k]) for k in ENGINEERING_ALL},
            "per_episode_engineering": [{k: finite(e.engineering.get(k)) for k in
                                         ENGINEERING_ALL} for e in self.per_episode],
        })
        return out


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
        agent: Anything with SB3's ``predict``, or a plain callable ``obs -> action``
            (:class:`CallablePolicy`). A controller name or ``sb3:DIR`` string is built
            with ``agents.evaluate.parse_agent`` first.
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
    agent = as_agent(agent)
    own_env = env is None
    if own_env:
        env = make_env(env_id, env_kwargs)
    from tqdm.auto import tqdm  # keeps `import agents` light (tqdm.auto probes for notebooks)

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
        regular_fraction=float(np.mean([e.regular for e in eps])),
        mean_lyapunov=_mean_finite(closed),
        open_loop_regular_fraction=float(np.mean([math.isfinite(x) and x < 0.0
                                                  for x in opened])),
        mean_open_loop_lyapunov=_mean_finite(opened),
        mean_effort=float(np.mean([e.effort for e in eps])),
        mean_dispersion=float(np.mean([e.dispersion for e in eps])),
        mean_kpis={k: _mean_finite([e.kpis[k] for e in eps]) for k in KPI_KEYS},
        mean_engineering={k: _mean_finite([e.engineering.get(k) for e in eps])
                          for k in ENGINEERING_ALL},
        episodes=episodes,
        seed=seed,
        agent=describe,
        per_episode=tuple(eps),
    )
