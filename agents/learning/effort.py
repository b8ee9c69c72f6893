"""The reward's effort weight while an agent trains: a fixed ramp, or one found in the run.

**The ramp** (issue 27, item 2's "effort weight fixed vs ramped up"): learn, then save.

The env's reward is ``r = -R - effort_weight · effort`` (R the return residual for
``reward="return"``, effort the mean squared action). A fixed weight trades two things at
once: measured on Fixed-small-v1 with ``sac-obs`` (200k env-steps, seed 0, 10 held-out
test episodes), weight 0.01 (the env's default) holds 1.0 of the episodes at a mean
effort of 0.397, 0.03 holds 1.0 at 0.253, and 0.1 and 0.3 learn nothing (0.0, at 0.096
and 0.020). A large weight from the start makes "no control" the first thing learnt.

:class:`EffortRamp` keeps the env's own weight while the agent learns to hold the orbit
and raises it afterwards, so that the policy it has found is pressed towards smaller
kicks:

    weight(p) = start                                        for p <= begin,
    weight(p) = start + (end - start) (p - begin) / (until - begin)   for begin < p < until,
    weight(p) = end                                          for p >= until,

with ``p`` the progress (the model's steps / the budget) and ``start`` the train env's
own ``effort_weight`` as built. It is set at every rollout's start through the env's
:meth:`gear_env.envs.state.CoreAccess.set_effort_weight`.

**What it reads.** The weight is a setting of the env's own observation-only reward (the
effort is the agent's own action): the record stays ``{"training_reads": "observation",
...}``. The scores do not use the reward, so deployment is unchanged.

The ramp is an entry's ``.train.yml`` key ``effort_ramp: {end: 0.05, begin: 0.5,
until: 0.9}`` (rl-zoo3 does not know it and trains the plain entry);
``agents.learning.training.train`` adds the callback and records the ramp in config.yml
(``curriculum``). Off-policy agents keep the transitions of the lower weights in their
replay buffer, so what they optimise follows the ramp with a lag of the buffer's length.

**The adaptive weight** (:class:`EffortAdapt`, key ``effort_adapt``): the ramp's end
differs between the control modes (0.07 holds Fixed, Damping affords 0.3), so no single
ramp serves the suite. This one raises the weight while the agent's own return residual
stays near its best and lowers it when the residual rises: a dual ascent on "least
effort subject to the hold", read from the observation-only reward alone.
"""

from __future__ import annotations

import json
from collections import deque
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecNormalize

from agents.learning.schedule import SettingSchedule
from gear_env import _validate as v
from gear_env.parallel import atomic_write_bytes

#: The ramp's defaults: raise the weight over 50 % .. 90 % of the budget.
BEGIN, UNTIL = 0.5, 0.9


def check_ramp(spec: Mapping[str, Any] | None) -> dict[str, float] | None:
    """The entry's ``effort_ramp`` key validated: ``{"end", "begin", "until"}`` or None.

    Raises:
        ValueError: For unknown keys, a missing or negative ``end``, or not
            0 <= begin < until <= 1.
    """
    if spec is None:
        return None
    if not isinstance(spec, Mapping) or "end" not in spec:
        raise ValueError(f"`effort_ramp` must be a mapping with end (and begin, until), got "
                         f"{spec!r}.")
    unknown = sorted(set(spec) - {"end", "begin", "until"})
    if unknown:
        raise ValueError(f"`effort_ramp` keys must be end, begin and until, got "
                         f"{', '.join(map(str, unknown))}.")
    end = v.nonnegative("effort_ramp.end", spec["end"])
    begin = v.nonnegative("effort_ramp.begin", spec.get("begin", BEGIN))
    until = v.finite("effort_ramp.until", spec.get("until", UNTIL))
    if not begin < until <= 1.0:
        raise ValueError(f"`effort_ramp` must have 0 <= begin < until <= 1, got begin "
                         f"{spec.get('begin', BEGIN)!r} and until {spec.get('until', UNTIL)!r}.")
    return {"end": end, "begin": begin, "until": until}


def ramp_weight(progress: float, *, start: float, end: float, begin: float = BEGIN,
                until: float = UNTIL) -> float:
    """The effort weight at ``progress`` ∈ [0, 1]: ``start``, linear to ``end``, then ``end``."""
    p = min(max(v.finite("progress", progress), 0.0), 1.0)
    if p <= begin:
        return float(start)
    if p >= until:
        return float(end)
    return float(start + (end - start) * (p - begin) / (until - begin))


class EffortRamp(SettingSchedule):
    """Set the train env's effort weight by :func:`ramp_weight` at the start of every rollout.

    Args:
        total_timesteps: The run's budget (progress = the model's steps / this).
        end: The weight from ``until`` on.
        begin, until: Shares of the budget where the ramp starts and ends.

    Attributes:
        start: The train env's own weight as built (read at the first call).
        history: ``(steps, weight)`` at each change.
    """

    def __init__(self, total_timesteps: int, *, end: float, begin: float = BEGIN,
                 until: float = UNTIL, verbose: int = 0):
        super().__init__(total_timesteps, verbose)
        spec = check_ramp({"end": end, "begin": begin, "until": until})
        self.end, self.begin, self.until = spec["end"], spec["begin"], spec["until"]
        self.start: float | None = None

    def weight(self) -> float:
        """The weight now."""
        return ramp_weight(self.progress, start=self.start, end=self.end, begin=self.begin,
                           until=self.until)

    value = weight

    def read_env(self, native) -> None:
        """Keep the env's effort weight as built: the ramp's start."""
        if self.start is None:  # the env as built (on a resume too: the run's env_kwargs)
            self.start = float(native.config.effort_weight)

    def apply_value(self, value: float) -> None:
        """Set the effort weight to ``value``."""
        self._native.set_effort_weight(value)


def record(spec: Mapping[str, float], start: float) -> dict[str, Any]:
    """The ramp as config.yml records it."""
    return {"effort_ramp": {"schedule": "constant, linear, then constant", "start": float(start),
                            **{k: float(spec[k]) for k in ("end", "begin", "until")}}}


#: The adaptive weight's defaults (:func:`check_adapt`).
ADAPT_DEFAULTS = {"slack": 0.1, "rate": 1.5, "begin": 0.25, "until": 0.75, "window": 512,
                  "max_weight": 1.0, "guard": False}


def check_adapt(spec: Mapping[str, Any] | None) -> dict[str, float] | None:
    """The entry's ``effort_adapt`` key validated and completed from ``ADAPT_DEFAULTS``.

    Raises:
        ValueError: For unknown keys, a value out of its range, or not
            0 <= begin < until <= 1.
    """
    if spec is None:
        return None
    if not isinstance(spec, Mapping):
        raise ValueError(f"`effort_adapt` must be a mapping of {', '.join(ADAPT_DEFAULTS)}, "
                         f"got {spec!r}.")
    unknown = sorted(set(spec) - set(ADAPT_DEFAULTS))
    if unknown:
        raise ValueError(f"`effort_adapt` keys must be among {', '.join(ADAPT_DEFAULTS)}, got "
                         f"{', '.join(map(str, unknown))}.")
    s = {**ADAPT_DEFAULTS, **spec}
    out = {"slack": v.positive("effort_adapt.slack", s["slack"]),
           "rate": v.positive("effort_adapt.rate", s["rate"]),
           "begin": v.nonnegative("effort_adapt.begin", s["begin"]),
           "until": v.finite("effort_adapt.until", s["until"]),
           "window": v.integer_at_least("effort_adapt.window", s["window"], 1),
           "max_weight": v.positive("effort_adapt.max_weight", s["max_weight"]),
           "guard": s["guard"]}
    if not isinstance(out["guard"], bool):
        raise ValueError(f"`effort_adapt.guard` must be true or false, got {s['guard']!r}.")
    if not out["begin"] < out["until"] <= 1.0:
        raise ValueError(f"`effort_adapt` must have 0 <= begin < until <= 1, got begin "
                         f"{s['begin']!r} and until {s['until']!r}.")
    return out


def adapt_step(weight: float, residual: float, best: float, *, slack: float, rate: float,
               env_steps: int, start: float, max_weight: float) -> float:
    """One update of the adaptive weight: a multiplicative dual step on the hold constraint.

    The constraint is ``residual <= (1 + slack) · best``. The log-weight moves by
    ``rate · g · env_steps / 1e5`` with ``g = clip((limit - residual) / (slack · best), -1, 1)``:
    +1 (full rate up) when the residual is at its best, 0 at the limit, -1 at twice the
    slack. The weight stays in ``[start, max_weight]``.
    """
    limit = (1.0 + slack) * best
    g = min(max((limit - residual) / (slack * best), -1.0), 1.0) if best > 0 else 1.0
    return float(min(max(weight * np.exp(rate * g * env_steps / 1e5), start), max_weight))


class EffortAdapt(SettingSchedule):
    """Raise the effort weight while the agent's own return residual stays near its best.

    The effort ramp's end is a number per control mode (0.07 holds Fixed, 0.3 is what
    Damping can afford; from-scratch.md). This schedule finds it in the run: it is the
    dual ascent of "least effort subject to the hold", with the hold read from the env's
    observation-only reward. Per vector step it records the sub-envs' mean return residual
    ``R = -(r + w · effort)`` (the reward without its effort term; ``effort`` the env's
    :attr:`~gear_env.envs.state.CoreAccess.last_effort`). ``residual`` is its mean over
    the last ``window`` vector steps (512: two 256-step episodes, so that the capture at
    each episode's start is always in it) and ``best`` the smallest such mean so far. From
    ``begin`` to ``until`` (shares of the budget) every rollout's start moves the weight by
    :func:`adapt_step`; before, it is the env's own, after, it stays where it got to.

    **What it reads.** The reward and the effort of the agent's own actions, both the
    env's observation-only signal: the record stays ``"observation"``. It needs
    ``reward="return"`` (the residual is then observation-only).

    **Resume.** The state (weight, best, the window) is written beside each checkpoint,
    ``checkpoints/effort_adapt_<steps>_steps.json``, and read back by a resumed run.

    **The guard** (``guard: true``; off in the shipped entry). Without it the weight
    stays, from ``until`` on, where the window left it. An off-policy agent's residual
    lags the weight by about its replay buffer, so a weight that rose too far shows only
    after ``until`` and is then kept. Measured with slack 0.2 and 0.5 (6 runs on Fixed
    and Windows, from-scratch.md): the residual crossed its limit at 0.69-0.75 of the
    budget, with the weight at 0.29-1.0, and every run ended at no control. With the
    guard, from ``until`` on the weight may still fall (the same step, never up) while
    the residual is beyond the limit.

    Args:
        total_timesteps: The run's budget.
        slack, rate, begin, until, window, max_weight, guard: See ``ADAPT_DEFAULTS``.
        save_dir: Where the state goes beside the checkpoints (None: not saved).
        save_every: Vector steps between saves (the CheckpointCallback's period).
        resume_steps: The checkpoint a resumed run continues from (None: a new run).
    """

    def __init__(self, total_timesteps: int, *, slack: float = 0.1, rate: float = 1.5,
                 begin: float = 0.25, until: float = 0.75, window: int = 512,
                 max_weight: float = 1.0, guard: bool = False, save_dir=None,
                 save_every: int = 1, resume_steps: int | None = None, verbose: int = 0):
        super().__init__(total_timesteps, verbose)
        spec = check_adapt({"slack": slack, "rate": rate, "begin": begin, "until": until,
                            "window": window, "max_weight": max_weight, "guard": guard})
        self.spec = spec
        self.save_dir = None if save_dir is None else Path(save_dir)
        self.save_every = v.integer_at_least("save_every", save_every, 1)
        self.start: float | None = None
        self.weight_now: float | None = None
        self.best = float("inf")
        self._window: deque[float] = deque(maxlen=spec["window"])
        self._last_update: int | None = None
        self._resume = resume_steps

    def state_path(self, steps: int) -> Path:
        """The state file written beside checkpoint ``steps``."""
        return self.save_dir / f"effort_adapt_{int(steps)}_steps.json"

    def read_env(self, native) -> None:
        """Keep the env's weight as built (the start); on a resume, load the saved state."""
        if self.start is not None:
            return
        if native.reward != "return":
            raise ValueError(f"`effort_adapt` reads the return residual and needs the env's "
                             f"reward='return', got reward={native.reward!r}.")
        self.start = float(native.config.effort_weight)
        self.weight_now = self.start
        if self._resume is not None and self.save_dir is not None:
            path = self.state_path(self._resume)
            if not path.is_file():
                raise ValueError(f"`resume` needs the effort weight's state {str(path)!r} "
                                 f"beside the checkpoint, found none.")
            st = json.loads(path.read_text())
            self.weight_now = float(st["weight"])
            self.best = float("inf") if st["best"] is None else float(st["best"])
            self._window.extend(st["window"])
            self._last_update = int(st["steps"])

    @property
    def residual(self) -> float | None:
        """The mean return residual of the last ``window`` vector steps (None until full)."""
        if len(self._window) < self._window.maxlen:
            return None
        return float(np.mean(self._window))

    def value(self) -> float:
        """The weight now, after this rollout's update."""
        now = int(self.num_timesteps)
        res = self.residual
        if res is not None:
            self.best = min(self.best, res)
            p = self.progress
            inside = self.spec["begin"] <= p < self.spec["until"]
            guarded = self.spec["guard"] and p >= self.spec["until"]
            if self._last_update is not None and (inside or guarded):
                step = adapt_step(
                    self.weight_now, res, self.best, slack=self.spec["slack"],
                    rate=self.spec["rate"], env_steps=now - self._last_update, start=self.start,
                    max_weight=self.spec["max_weight"])
                self.weight_now = step if inside else min(step, self.weight_now)
        self._last_update = now
        return self.weight_now

    def apply_value(self, value: float) -> None:
        """Set the effort weight to ``value``."""
        self._native.set_effort_weight(value)

    def _on_step(self) -> bool:
        venv = self.training_env
        # the env's own reward: VecNormalize's original one where it scales rewards
        r = np.asarray(venv.get_original_reward() if isinstance(venv, VecNormalize)
                       else self.locals["rewards"], dtype=np.float64)
        eff = self._native.last_effort
        # an autoreset step gives reward 0 at effort 0 and is skipped (a real step's residual
        # is > 0 but on a float-exact orbit, which the Δω noise rules out)
        live = ~((r == 0.0) & (eff == 0.0))
        if live.any():
            self._window.append(float(np.mean(-(r[live] + self.weight_now * eff[live]))))
        if self.save_dir is not None and self.n_calls % self.save_every == 0:
            state = {"steps": int(self.num_timesteps), "weight": self.weight_now,
                     "best": self.best if np.isfinite(self.best) else None,  # strict JSON
                     "window": list(self._window)}
            atomic_write_bytes(self.state_path(self.num_timesteps),
                               json.dumps(state, allow_nan=False).encode())
        return True


def record_adapt(spec: Mapping[str, float], start: float) -> dict[str, Any]:
    """The adaptive weight as config.yml records it."""
    return {"effort_adapt": {"schedule": "constant, adaptive (hold-constrained), then constant",
                             "start": float(start), **{k: spec[k] for k in ADAPT_DEFAULTS}}}
