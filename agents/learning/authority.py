"""An authority curriculum (issue 27, item 4): train at a wider actuator band, end at the task's.

``ppo-band`` is ``ppo-obs`` (PPO from scratch on the env's observation-only
``reward="return"``, the env's own resets) whose train env's band starts wider and
narrows to the task's own band while it trains. The diagnosis scout
(docs/results/diagnosis_scout.md) found PPO at 0.00 at v1's 1 % band in every cell and at
1.00 with the 5 % band (with the privileged twin reward): the authority is the lead.

**The schedule** (:func:`band_factor`). With progress ``p = steps / budget`` the band is
``task_band · factor(p)``, where

    factor(p) = start_factor ** (1 - p / narrow_share)   for p < narrow_share,
    factor(p) = 1                                        afterwards,

geometric from ``start_factor`` (default 5: 5 % for v1's 1 % frequency band, 2.5 % Δξ
for Damping's 0.5 %) down to 1 over the first ``narrow_share`` (default 0.6) of the
budget, then the task's band to the end: the last 40 % of training is the test env
itself. Geometric, because a gain learnt at one band must still capture the orbit after
the band shrinks, so each equal step of progress shrinks it by the same ratio (5^(1/0.6)
per budget, about 2.1x per 30 % of it).

**What the policy's action means.** The action stays the env's own a ∈ [-1, 1] *of the
current band* (ω = ω0 (1 + max_detuning · a), Δξ = max_damping · (a + 1) / 2): the same
a commands a smaller detuning as the band narrows, so the policy has to grow its gain.
At the end of the schedule the train env is the task's env exactly, so the saved policy
is deployed at the task's band (the run's config.yml keeps the task's env keywords, and
``agents.evaluate`` reads the band from there or from the test split).

**What it reads.** The band is a setting of the env (``set_authority`` on the native
vector env, :meth:`gear_env.envs.state.CoreAccess.set_authority`); the reward, the
resets and the observation stay the env's own, so the record stays
``{"training_reads": "observation", "teacher": None, "hybrid": False}``.

``ppo-band-lyap`` is its privileged reference: ``ppo.yml``'s entry (``reward="lyapunov"``,
the twin of the true state: ``["twin-reward"]``) with the same curriculum. It asks
whether the curriculum carries a policy that learns at the wide band down to the task's;
it is not from scratch.

The curriculum is set in the entry's ``.train.yml`` (``authority: {start_factor: 5,
narrow_share: 0.6}``, a key of our trainer that rl-zoo3 does not know: rl-zoo3 trains
``ppo-band.yml`` as the plain ``ppo-obs`` entry); ``agents.learning.training.train``
then adds :class:`AuthorityCurriculum` to the run's callbacks and writes the schedule
into config.yml (``curriculum``). Only the band of the control mode's action changes:
``max_detuning`` for ``control="frequency"``, ``max_damping`` for ``"damping"``, both
for ``"both"``. EvalCallback's env (the best model's judge) stays at the task's band.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from agents.learning.schedule import SettingSchedule
from gear_env import _validate as v

#: What ``ppo-band`` reads in training (issue 27's "learned" record).
READS = {"training_reads": "observation", "teacher": None, "hybrid": False}
#: What ``ppo-band-lyap`` reads: ppo.yml's reward="lyapunov", a twin of the true state.
PRIVILEGED_READS = {"training_reads": ["twin-reward"], "teacher": None, "hybrid": False}
#: The entries with an authority curriculum, and their SB3 algorithm.
NAMES = {"ppo-band": "ppo", "ppo-band-lyap": "ppo"}
#: The schedule's defaults: 5x the task's band, narrowed over the first 60 % of the budget.
START_FACTOR = 5.0
NARROW_SHARE = 0.6
#: The band keywords each control mode's action scales.
BANDS = {"frequency": ("max_detuning",), "damping": ("max_damping",),
         "both": ("max_detuning", "max_damping")}


def check_schedule(spec: Mapping[str, Any] | None) -> dict[str, float] | None:
    """The entry's ``authority`` key validated: ``{"start_factor", "narrow_share"}`` or None.

    Raises:
        ValueError: For unknown keys, ``start_factor`` < 1 or ``narrow_share`` outside (0, 1].
    """
    if spec is None:
        return None
    if not isinstance(spec, Mapping):
        raise ValueError(f"`authority` must be a mapping with start_factor and narrow_share, "
                         f"got {spec!r}.")
    unknown = sorted(set(spec) - {"start_factor", "narrow_share"})
    if unknown:
        raise ValueError(f"`authority` keys must be start_factor and narrow_share, got "
                         f"{', '.join(map(str, unknown))}.")
    start = v.finite("authority.start_factor", spec.get("start_factor", START_FACTOR))
    if start < 1.0:
        raise ValueError(f"`authority.start_factor` must be a number >= 1 (the band starts at "
                         f"least as wide as the task's), got {spec.get('start_factor')!r}.")
    share = v.positive("authority.narrow_share", spec.get("narrow_share", NARROW_SHARE))
    if share > 1.0:
        raise ValueError(f"`authority.narrow_share` must be in (0, 1], got "
                         f"{spec.get('narrow_share')!r}.")
    return {"start_factor": start, "narrow_share": share}


def band_factor(progress: float, *, start_factor: float = START_FACTOR,
                narrow_share: float = NARROW_SHARE) -> float:
    """The band's multiple of the task's at ``progress`` ∈ [0, 1] of the budget.

    ``start_factor ** (1 - progress / narrow_share)`` before ``narrow_share``, then 1:
    ``start_factor`` at 0, non-increasing, exactly 1 from ``narrow_share`` on.
    """
    p = min(max(v.finite("progress", progress), 0.0), 1.0)
    if p >= narrow_share:
        return 1.0
    return float(start_factor ** (1.0 - p / narrow_share))


def task_band(config) -> dict[str, float]:
    """The band keywords of an ``EnvConfig``'s control mode and their values: the task's band."""
    return {k: float(getattr(config, k)) for k in BANDS[config.control]}


class AuthorityCurriculum(SettingSchedule):
    """Set the train env's band by :func:`band_factor` at the start of every rollout.

    Args:
        total_timesteps: The run's budget (progress = the model's steps / this).
        start_factor: The band's multiple of the task's at the start (>= 1).
        narrow_share: Share of the budget over which it narrows to the task's band.

    Attributes:
        task_band: The train env's own band at the start, ``{keyword: value}``.
        history: ``(steps, factor)`` at each change of the band.
    """

    def __init__(self, total_timesteps: int, *, start_factor: float = START_FACTOR,
                 narrow_share: float = NARROW_SHARE, verbose: int = 0):
        super().__init__(total_timesteps, verbose)
        sched = check_schedule({"start_factor": start_factor, "narrow_share": narrow_share})
        self.start_factor, self.narrow_share = sched["start_factor"], sched["narrow_share"]
        self.task_band: dict[str, float] | None = None

    def factor(self) -> float:
        """The band's multiple of the task's now."""
        return band_factor(self.progress, start_factor=self.start_factor,
                           narrow_share=self.narrow_share)

    value = factor

    def read_env(self, native) -> None:
        """Keep the env's band as built: the task's."""
        if self.task_band is None:  # the env as built is the task (also on a resume)
            self.task_band = task_band(native.config)

    def apply_value(self, value: float) -> None:
        """Set the band to ``value`` times the task's."""
        self._native.set_authority(**{k: b * value for k, b in self.task_band.items()})

    def _on_training_end(self) -> None:
        # The model leaves training at the task's band (factor 1 once narrow_share is past;
        # an interrupted budget ends at the task's band too, as it is deployed).
        self._native.set_authority(**self.task_band)


def record(spec: Mapping[str, float], task_band: Mapping[str, float]) -> dict[str, Any]:
    """The curriculum as config.yml records it: schedule, start and end band per keyword."""
    return {"authority": {
        "schedule": "geometric, then the task's band",
        "start_factor": spec["start_factor"], "narrow_share": spec["narrow_share"],
        "start": {k: b * spec["start_factor"] for k, b in task_band.items()},
        "end": dict(task_band)}}
