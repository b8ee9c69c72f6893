"""An effort ramp (issue 27, item 2's "effort weight fixed vs ramped up"): learn, then save.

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
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from agents.learning.schedule import SettingSchedule
from gear_env import _validate as v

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
