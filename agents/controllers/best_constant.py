"""``best-constant``: the best constant action on a grid, chosen on the train split.

The strongest open-loop baseline: no feedback at all, only the operating point. Every
action on a grid over the action range (``grid`` points per channel, −1 to 1, or the
values given) is run for ``episodes`` episodes of the *train* split from training seeds
(``agents.controllers.tuning``) and scored with ``agents.evaluate``'s closed-loop judge. The winner
has the highest regular fraction; ties go to the smaller effort Σ a² and then to the
higher mean return (``criterion="regular"``, the default), or the winner has the
highest mean return (``criterion="reward"``). It is then applied, unchanged, wherever
the controller is evaluated.

Reads nothing at all when it acts (a constant); its choice was made from episode
scores on the train split, as an agent's training is. The choice is cached per (train
env id, keywords, grid, episodes, seed, criterion) for the process, and, with
``cache="PATH.json"``, in a JSON file that later processes read (written atomically).
"""

from __future__ import annotations

import itertools
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from agents.controllers.base import Controller, EnvInfo
from agents.controllers.tuning import (
    TUNE_SEED,
    check_tuning_seeds,
    config_key,
    make_train_env,
    resolve_train_split,
)
from agents.evaluation.scores import evaluate
from gear_env import _validate as v

CRITERIA = ("regular", "reward")
_CHOICE_CACHE: dict[tuple, dict[str, Any]] = {}


def clear_cache() -> None:
    """Forget every cached choice (the process-wide cache; files are left alone)."""
    _CHOICE_CACHE.clear()


def grid_values(grid) -> tuple[float, ...]:
    """The grid of one channel: ``grid`` evenly spaced points in [−1, 1], or the values given."""
    if isinstance(grid, (int, np.integer)) and not isinstance(grid, bool):
        n = v.integer_at_least("grid", grid, 2)
        return tuple(float(x) for x in np.linspace(-1.0, 1.0, n))
    try:
        vals = tuple(float(x) for x in grid)
    except (TypeError, ValueError):
        raise ValueError(f"`grid` must be a number of points (≥ 2) or a list of actions in "
                         f"[-1, 1], got {grid!r}.") from None
    if not vals or not all(np.isfinite(vals)) or any(abs(x) > 1.0 for x in vals):
        raise ValueError(f"`grid` must be a number of points (≥ 2) or a list of actions in "
                         f"[-1, 1], got {grid!r}.")
    return vals


def choose(train_env_id: str, train_env_kwargs, *, grid=21, episodes: int = 5,
           seed: int = TUNE_SEED, criterion: str = "regular", cache: str | None = None
           ) -> dict[str, Any]:
    """Score every grid action on the train split and return the winner.

    Returns:
        ``{"action": [...], "regular_fraction", "mean_return", "mean_lyapunov",
        "rows": [{"action", "regular_fraction", "mean_return", "mean_lyapunov",
        "mean_effort"}, ...]}``.
    """
    values = grid_values(grid)
    seed, episodes = check_tuning_seeds(seed, episodes)
    criterion = v.choice("criterion", criterion, CRITERIA)
    kwargs = dict(train_env_kwargs or {})
    key = (config_key(train_env_id, kwargs), values, episodes, seed, criterion)
    if key in _CHOICE_CACHE:
        return _CHOICE_CACHE[key]
    skey = json.dumps([str(x) for x in key])
    stored = _read_cache(cache).get(skey) if cache else None
    if stored is not None:
        _CHOICE_CACHE[key] = stored
        return stored
    env = make_train_env(train_env_id, kwargs)
    try:
        info = EnvInfo.from_env(env)
        rows = []
        for action in itertools.product(values, repeat=info.action_dim):
            ctl = _Constant(info, np.array(action))
            res = evaluate(ctl, env=env, episodes=episodes, seed=seed)
            rows.append({"action": [float(a) for a in action],
                         "regular_fraction": res.regular_fraction,
                         "mean_return": res.mean_return,
                         "mean_lyapunov": res.mean_lyapunov,
                         "mean_effort": res.mean_effort})
    finally:
        env.close()
    if criterion == "regular":
        best = max(rows, key=lambda r: (r["regular_fraction"], -sum(a * a for a in r["action"]),
                                        r["mean_return"]))
    else:
        best = max(rows, key=lambda r: r["mean_return"])
    out = {"action": best["action"], "regular_fraction": best["regular_fraction"],
           "mean_return": best["mean_return"], "mean_lyapunov": best["mean_lyapunov"],
           "rows": rows}
    _CHOICE_CACHE[key] = out
    if cache:
        _write_cache(cache, skey, out)
    return out


def _read_cache(path) -> dict[str, Any]:
    p = Path(path)
    if not p.is_file():
        return {}
    try:
        return json.loads(p.read_text())
    except (OSError, json.JSONDecodeError):
        raise ValueError(f"`cache` must be a JSON file written by best-constant, got "
                         f"{str(path)!r} that does not parse.") from None


def _write_cache(path, skey: str, value: dict[str, Any]) -> None:
    """Add one choice to the JSON cache file (atomic replace)."""
    p = Path(path)
    data = _read_cache(p)
    data[skey] = value
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=p.name, suffix=".tmp")
    with os.fdopen(fd, "w") as fh:
        json.dump(data, fh)
    os.replace(tmp, p)


class _Constant(Controller):
    """One fixed action (the candidates of the grid)."""

    name = "constant"

    def __init__(self, info: EnvInfo, action: np.ndarray):
        super().__init__(info)
        self.action = np.asarray(action, dtype=np.float32)

    def _act(self, obs):
        return np.broadcast_to(self.action, (obs.shape[0], self.info.action_dim))


class BestConstant(Controller):
    """The best constant action of a grid, chosen on the train split.

    Reads: nothing at run time (``reads = "observation"``: it acts like an agent, and its
    choice comes from closed-loop scores on the train split, never from the test split).

    Args:
        info: The env.
        env: The env it acts on (made with ``gymnasium.make``); the choice is made on its
            train split (``agents.controllers.tuning.train_env_of``). Or give ``train_env_id`` (and
            ``train_env_kwargs``).
        train_env_id: The env id of the tuning episodes.
        train_env_kwargs: Its keywords.
        grid: Points per channel in [−1, 1] (default 21: steps of 0.1), or the values.
        episodes: Tuning episodes per grid action (default 5).
        seed: First tuning seed (default ``agents.controllers.tuning.TUNE_SEED``).
        criterion: "regular" (default) or "reward" (see the module docstring).
        cache: Optional JSON file that keeps the choice across processes.
    """

    name = "best-constant"
    reads = "observation"

    def __init__(self, info: EnvInfo, *, env=None, train_env_id: str | None = None,
                 train_env_kwargs=None, grid=21, episodes: int = 5, seed: int = TUNE_SEED,
                 criterion: str = "regular", cache: str | None = None):
        super().__init__(info)
        self.train_env_id, self.train_env_kwargs = resolve_train_split(
            "best-constant", env, train_env_id, train_env_kwargs)
        self.grid = grid_values(grid)
        self.seed, self.episodes = check_tuning_seeds(seed, episodes)
        self.criterion = v.choice("criterion", criterion, CRITERIA)
        self.choice = choose(self.train_env_id, self.train_env_kwargs, grid=self.grid,
                             episodes=self.episodes, seed=self.seed, criterion=self.criterion,
                             cache=cache)
        a = np.asarray(self.choice["action"], dtype=np.float32)
        if a.shape != (info.action_dim,):
            raise ValueError(f"`train_env_id` {self.train_env_id!r} must have the env's "
                             f"{info.action_dim} action(s), got {a.shape[0]}.")
        self.action = a

    def _act(self, obs):
        return np.broadcast_to(self.action, (obs.shape[0], self.info.action_dim))

    def describe(self) -> dict[str, Any]:
        """Settings for the results page (and the choice)."""
        return {"name": self.name, "reads": self.reads, "train_env": self.train_env_id,
                "grid": list(self.grid), "episodes": self.episodes, "seed": self.seed,
                "criterion": self.criterion, "action": self.action.tolist(),
                "train_regular_fraction": self.choice["regular_fraction"]}
