"""The benchmark's task suite: registered, versioned train and test splits.

Two tiers are registered side by side (Gymnasium's convention: a changed default is a
new ``-vN``; older ids stay registered and unchanged; docs/SUITE.md has the history):

- **v0, large authority** (``…-v0``, :data:`SPLITS_V0`): a ±5 % detuning band at the
  paper's middle noise. A saturated constant detuning solves every v0 task but Plant
  (issue 20), so v0 measures choosing the sign of the largest detuning; its score's 1
  is the best classical controller.
- **v1, small authority** (``…-v1``, :data:`SPLITS_V1`): a ±1 % band at a tenth of the
  paper's lowest noise, where, on every v1 test split, no-control, random and every
  constant of a grid over the action range are at most 0.3 regular and a privileged
  feedback ceiling (``Split.ceiling``) at least 0.8 (20 episodes, measured by
  ``python -m agents.feasibility``). Its score's 1 is that ceiling. Tasks that cannot
  meet both rules at any measured setting are not in v1 (docs/SUITE.md says which).

The rest of this docstring describes v0.

Every split is its own Gymnasium id whose registered keyword defaults *are* the task,
so ``gym.make(id)`` is all a client needs. The splits of one task share its ``task``
name. A test split holds out what training never sees: operating points (ω0 windows,
speed profiles), plant-parameter ranges and sensor-noise levels, and always the
episode seeds (:data:`TEST_SEED`).

Every task starts from the same chaotic gear. What varies is listed in the ``varies``
field of each :class:`Split`, and ``gear-env suite`` prints the table:

- ``Fixed``: the fixed chaotic point of ``HelicalGear-v0`` (ω0 = 1.2, variance 0.00522).
- ``Windows``: generalisation over the chaotic ω windows: train in 1.19–1.23, test in
  the held-out window 1.53–1.58 and in the extrapolated range 1.24–1.28.
- ``RunUp``: a speed profile that runs up into a chaotic window, dwells there while
  crossing it slowly, and coasts down; the test profile dwells in the other window.
- ``Plant``: an unknown plant. μ, the damping ratios, f_at and the stiffness mode are
  drawn per episode and hidden from the agent; the test ranges are held out.
- ``Sensing``: only x13 (the transmission error) is observed, with sensor noise, and the
  actuator is rate-limited; the test split has more sensor noise and other ω0.
- ``Damping``: damping control with a budget (Δξ ≤ 0.005) small enough that random
  damping does not regularise the gear.

Why these numbers: the windows are those of
``gear_env.analysis.regime.chaotic_windows(variance=0.00522, steps_per_period=128)``
(1.19–1.28 and 1.52–1.59); the plant ranges keep the gear chaotic at ω0 ≈ 1.2 (larger
damping or a smaller f_at make it periodic by itself, which would make the task
trivial); the difficulty of each test split (``no-control`` and ``random`` at most 0.3
closed-loop regular) is measured by ``python -m agents.suite_reference`` and reported
in the suite tables (README.md, docs/SUITE.md), and written to ``gear_env/suite_reference.json``, which
:func:`normalized_score` reads.

Redesigned after that measurement (10 episodes from each test split's eval seed):
the RunUp test profile (first 1.45 → 1.52 → 1.59 → 1.50: random control 0.4 regular)
now dwells in the core of the window, 1.535 → 1.575; the Damping budget (first
0.007: random damping 0.4 regular on the test split) is now 0.005 on both splits.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from dataclasses import dataclass, field
from typing import Any

#: First episode seed of every evaluation on a test split (held out from training,
#: which uses seeds from 0 and ``agents.evaluate``'s default 1_000_000 for train splits).
TEST_SEED = 2_000_000
#: Version of the suite: the newest tier's ``-vN``. A changed registered default is a
#: new version; older ids stay registered and unchanged (Gymnasium's convention).
VERSION = 1
#: Steps per episode of every suite task (the ``TimeLimit`` of ``gym.make``).
EPISODE_STEPS = 256
ENTRY_POINT = "gear_env.envs.helical_gear:HelicalGearEnv"
VECTOR_ENTRY_POINT = "gear_env.envs.vector:HelicalGearVectorEnv"

# The chaotic windows of the default model at the default noise (see the module doc).
_TRAIN_WINDOW = (1.19, 1.23)
_HELD_OUT_WINDOW = (1.53, 1.58)
_EXTRAPOLATED = (1.24, 1.28)
_NOISE = 0.00522  # paper: the middle variance level

# Speed profiles, as (agent step, ω0) knots joined linearly: a run-up of 32 steps into
# the window, a slow crossing of 192 steps, and a coast-down of 32 steps.
_PROFILE_TRAIN = ((0, 1.10), (32, 1.19), (224, 1.27), (256, 1.15))
# The test profile dwells inside 1.535–1.575, the core of the held-out window 1.52–1.59:
# the first design (1.45 → 1.52 → 1.59 → 1.50, as the train profile's shape) left
# random control 4/10 regular episodes (measured by agents.suite_reference), above
# the difficulty bound 0.3; this one measured 0.1 (no control) and 0.2 (random).
_PROFILE_TEST = ((0, 1.48), (24, 1.535), (232, 1.575), (256, 1.50))
# The damping budget Δξ ≤ 0.005: with 0.007 random damping regularised 4/10 episodes of
# the held-out window (max-damping 7/10); with 0.005 random measured 0.1.
_DAMPING_BUDGET = 0.005

# Per-episode plant draws (hidden from the agent): uniform ranges, and the stiffness
# mode with equal probability. ``xi_scale`` multiplies every damping ratio ξ_i1, ξ_i2.
_PLANT_TRAIN = {
    "mu": (0.0, 0.3),
    "xi_scale": (0.85, 1.05),
    "f_at": (0.2, 0.23),
    "stiffness": ("constant", "contact-length"),
}
_PLANT_TEST = {
    "mu": (0.3, 0.5),
    "xi_scale": (0.8, 0.85),
    "f_at": (0.23, 0.25),
    "stiffness": ("constant", "contact-length"),
}


@dataclass(frozen=True)
class Split:
    """One registered split of a suite task.

    Attributes:
        id: The Gymnasium id, ``gear_env/<Task>-<split>-v<VERSION>``.
        task: The task name, shared by its splits.
        split: "train", "test" or "test-extrapolated".
        description: One sentence: what the agent faces.
        varies: What varies between episodes (and what the test holds out).
        kwargs: The registered env keywords: the task itself.
        eval_seed: First seed of evaluation episodes on this split.
        version: The suite version of the id (its ``-vN``).
        tier: "large-authority" (v0: a saturated constant solves it) or
            "small-authority" (v1: no constant does, a privileged feedback does).
        ceiling: The controller whose measured regular fraction is this split's
            normalised score of 1: for v1 the privileged ceiling's ``agents.evaluate
            --agent`` name, for v0 the best classical controller of the reference JSON.
        model: The gear model the split runs on ("default": MODEL.md's).
        generalisation: For a test split, "interpolation" (the train split's
            distribution on held-out seeds) or "extrapolation" (outside the train
            split's range); "" for a train split.
    """

    id: str
    task: str
    split: str
    description: str
    varies: str
    kwargs: dict[str, Any] = field(default_factory=dict)
    eval_seed: int = TEST_SEED
    version: int = 0
    tier: str = "large-authority"
    ceiling: str | None = None
    model: str = "default"
    generalisation: str = ""

    def as_dict(self) -> dict[str, Any]:
        """The JSON record of ``gear-env suite --json``."""
        ceiling = self.ceiling
        if ceiling is None:  # v0: the best classical controller of the reference JSON
            ref = references()["references"].get(self.id)
            ceiling = None if ref is None else ref["best"]
        return {"id": self.id, "task": self.task, "split": self.split,
                "description": self.description, "version": self.version, "tier": self.tier,
                "ceiling": ceiling, "model": self.model,
                "generalisation": self.generalisation}


def _id(task: str, split: str, version: int = 0) -> str:
    name = {"train": "train", "test": "test", "test-extrapolated": "extrap"}[split]
    # v1 carries its tier in the name: under the same name Gymnasium would call every v0
    # id "out of date" (a DeprecationWarning on each gym.make), but v0 is a tier kept
    # beside v1, not one it replaces.
    tier = "-small" if version == 1 else ""
    return f"gear_env/{task}-{name}{tier}-v{version}"


def _split(task, split, description, varies, eval_seed=TEST_SEED, **kwargs) -> Split:
    return Split(_id(task, split), task, split, description, varies, kwargs, eval_seed)


SPLITS_V0: tuple[Split, ...] = (
    _split(
        "Fixed", "train", "Keep the gear periodic at the fixed chaotic point ω0 = 1.2 (today's v0 task).",
        "Δω noise only", eval_seed=1_000_000, omega0=1.2, variance=_NOISE,
    ),
    _split(
        "Fixed", "test", "The fixed chaotic point on held-out episode seeds.",
        "Δω noise only; held-out seeds", omega0=1.2, variance=_NOISE,
    ),
    _split(
        "Windows", "train", "Regularise any ω0 of the chaotic window 1.19–1.23.",
        "ω0 ~ U(1.19, 1.23)", eval_seed=1_000_000, omega0=_TRAIN_WINDOW, variance=_NOISE,
    ),
    _split(
        "Windows", "test", "Regularise the held-out chaotic window 1.53–1.58.",
        "ω0 ~ U(1.53, 1.58), a window never trained on", omega0=_HELD_OUT_WINDOW, variance=_NOISE,
    ),
    _split(
        "Windows", "test-extrapolated", "Regularise ω0 beyond the trained range, 1.24–1.28.",
        "ω0 ~ U(1.24, 1.28), extrapolated", omega0=_EXTRAPOLATED, variance=_NOISE,
    ),
    _split(
        "RunUp", "train",
        "Keep the gear periodic while the speed runs up into, across and out of a chaotic window.",
        "ω0 profile 1.10 → 1.19 → 1.27 → 1.15", eval_seed=1_000_000,
        scenario="profile", profile=_PROFILE_TRAIN, variance=_NOISE,
    ),
    _split(
        "RunUp", "test", "The same manoeuvre inside the held-out window 1.52–1.59.",
        "ω0 profile 1.48 → 1.535 → 1.575 → 1.50, never trained on",
        scenario="profile", profile=_PROFILE_TEST, variance=_NOISE,
    ),
    _split(
        "Plant", "train",
        "Regularise a gear whose friction, damping, TE amplitude and stiffness are unknown.",
        "μ ∈ [0, 0.3], ξ × [0.85, 1.05], f_at ∈ [0.2, 0.23], stiffness mode, hidden; ω0 ∈ [1.19, 1.23]",
        eval_seed=1_000_000, omega0=_TRAIN_WINDOW, variance=_NOISE, plant=_PLANT_TRAIN,
    ),
    _split(
        "Plant", "test", "The unknown plant drawn from held-out parameter ranges.",
        "μ ∈ [0.3, 0.5], ξ × [0.8, 0.85], f_at ∈ [0.23, 0.25], hidden; ω0 ∈ [1.19, 1.23]",
        omega0=_TRAIN_WINDOW, variance=_NOISE, plant=_PLANT_TEST,
    ),
    _split(
        "Sensing", "train", "Control from a noisy transmission-error sensor through a rate-limited actuator.",
        "observe x13 only, sensor noise σ = 0.02, |Δa| ≤ 0.1 per step; ω0 ∈ [1.19, 1.23]",
        eval_seed=1_000_000, omega0=_TRAIN_WINDOW, variance=_NOISE, observe="x13",
        sensor_noise=0.02, rate_limit=0.1,
    ),
    _split(
        "Sensing", "test", "The same sensing and actuation with twice the sensor noise, on held-out ω0.",
        "sensor noise σ = 0.04; ω0 ∈ [1.24, 1.28]",
        omega0=_EXTRAPOLATED, variance=_NOISE, observe="x13", sensor_noise=0.04, rate_limit=0.1,
    ),
    _split(
        "Damping", "train", "Regularise the gear with a small damping budget, Δξ ≤ 0.005.",
        "ω0 ∈ [1.19, 1.23]", eval_seed=1_000_000, control="damping", max_damping=_DAMPING_BUDGET,
        omega0=_TRAIN_WINDOW, variance=_NOISE,
    ),
    _split(
        "Damping", "test", "The damping budget on the held-out window 1.53–1.58.",
        "ω0 ∈ [1.53, 1.58], never trained on", control="damping", max_damping=_DAMPING_BUDGET,
        omega0=_HELD_OUT_WINDOW, variance=_NOISE,
    ),
)

# v0 test splits: what they hold out of their train split (metadata; the envs are unchanged).
_V0_GENERALISATION = {"Fixed": "interpolation"}
SPLITS_V0 = tuple(
    dataclasses.replace(s, generalisation="" if s.split == "train"
                        else _V0_GENERALISATION.get(s.task, "extrapolation"))
    for s in SPLITS_V0
)

# ----------------------------------------------------------------------------------
# v1: the small-authority tier (issue 20), chosen from agents.feasibility's map
# ----------------------------------------------------------------------------------

#: v1's authority: a 1 % detuning band, Ω = ω0 (1 ± 0.01).
V1_MAX_DETUNING = 0.01
#: v1's noise: a tenth of the paper's lowest variance level (5.22e-4).
V1_NOISE = 5.22e-5
#: The privileged ceiling of v1 (``agents.evaluate --agent`` name): periodic LQR on the
#: 14-state of the orbit at the episode's ω0. No Plant task in v1: its per-episode
#: ``oracle`` measured at most 0.7 regular on every plant range tried (docs/SUITE.md).
V1_CEILING = "lqr"
#: v1's damping budget Δξ ≤ 0.005 (v0's); its ceiling is the one-sided saturated OGY
#: (the one-sided periodic LQR measured 0/20 regular there).
V1_DAMPING_BUDGET = 0.005
V1_DAMPING_CEILING = "ogy-saturated"
# In the default model at V1_NOISE the chaotic window around ω0 = 1.2 is ~1.19-1.23 and a
# 1 % constant leaves it at its edges; Windows trains in its lower core and is tested on
# the next, never-trained stretch of the same window (no second window is chaotic there).
_V1_TRAIN_WINDOW = (1.195, 1.205)
_V1_EXTRAPOLATED = (1.205, 1.215)
# Sensing's rate limit |Δa| per step: v0's 0.1 leaves the privileged LQR 0/20 regular
# (its kicks cannot be applied in one step), 0.3 too (0/20); 1.0 leaves it 20/20.
_V1_RATE_LIMIT = 1.0


def _v1(task, split, description, varies, *, ceiling=V1_CEILING, generalisation="",
        eval_seed=TEST_SEED, **kwargs) -> Split:
    band = ({"max_damping": V1_DAMPING_BUDGET} if kwargs.get("control") == "damping"
            else {"max_detuning": V1_MAX_DETUNING})
    kw = {**band, "variance": V1_NOISE, **kwargs}
    return Split(_id(task, split, 1), task, split, description, varies, kw, eval_seed,
                 version=1, tier="small-authority", ceiling=ceiling,
                 generalisation="" if split == "train" else generalisation)


SPLITS_V1: tuple[Split, ...] = (
    _v1("Fixed", "train", "Keep the gear periodic at ω0 = 1.2 with a 1 % detuning band and "
        "small noise.", "Δω noise only (variance 5.22e-5)", eval_seed=1_000_000, omega0=1.2),
    _v1("Fixed", "test", "The same task on held-out episode seeds.",
        "Δω noise only; held-out seeds", generalisation="interpolation", omega0=1.2),
    _v1("Windows", "train", "Regularise any ω0 of 1.195–1.205 with a 1 % band.",
        "ω0 ~ U(1.195, 1.205)", eval_seed=1_000_000, omega0=_V1_TRAIN_WINDOW),
    _v1("Windows", "test-extrapolated", "Regularise ω0 beyond the trained range, 1.205–1.215.",
        "ω0 ~ U(1.205, 1.215), extrapolated", generalisation="extrapolation",
        omega0=_V1_EXTRAPOLATED),
    _v1("Sensing", "train", "Control from a noisy transmission-error sensor through a "
        "rate-limited 1 % actuator.",
        f"observe x13 only, sensor noise σ = 0.02, |Δa| ≤ {_V1_RATE_LIMIT:g} per step; ω0 = 1.2",
        eval_seed=1_000_000, omega0=1.2, observe="x13", sensor_noise=0.02,
        rate_limit=_V1_RATE_LIMIT),
    _v1("Sensing", "test", "The same sensing and actuation with twice the sensor noise.",
        "sensor noise σ = 0.04, extrapolated", generalisation="extrapolation", omega0=1.2,
        observe="x13", sensor_noise=0.04, rate_limit=_V1_RATE_LIMIT),
)

SPLITS_V1 += (
    _v1("Damping", "train", "Regularise the gear at ω0 = 1.2 with a damping budget "
        "Δξ ≤ 0.005 and small noise.", "Δω noise only (variance 5.22e-5)",
        ceiling=V1_DAMPING_CEILING, eval_seed=1_000_000, omega0=1.2, control="damping"),
    _v1("Damping", "test", "The damping budget on held-out episode seeds.",
        "Δω noise only; held-out seeds", ceiling=V1_DAMPING_CEILING,
        generalisation="interpolation", omega0=1.2, control="damping"),
)

# The two-stage train (gear_env/TwoStage-v0) has no v1 split: its feasibility map
# (python -m agents.feasibility_twostage, docs/results/feasibility_twostage.md) has no
# feasible cell (the privileged train-lqr is 0.00 regular in all 9; docs/SUITE.md).

#: Every registered split: the v0 tier, then v1.
SPLITS: tuple[Split, ...] = SPLITS_V0 + SPLITS_V1
#: The tasks of v0 (``agents.benchmark``'s) and of v1.
TASKS: tuple[str, ...] = tuple(dict.fromkeys(s.task for s in SPLITS_V0))
TASKS_V1: tuple[str, ...] = tuple(dict.fromkeys(s.task for s in SPLITS_V1))


def get(env_id: str) -> Split:
    """The split registered as ``env_id``.

    Raises:
        ValueError: If ``env_id`` is not a suite id.
    """
    for s in SPLITS:
        if s.id == env_id:
            return s
    ids = ", ".join(s.id for s in SPLITS)
    raise ValueError(f"`env_id` must be a suite id ({ids}), got {env_id!r}.")


def splits_of(task: str, version: int = 0) -> tuple[Split, ...]:
    """The splits of one task of suite ``version`` (default 0, the benchmark's), train first.

    Raises:
        ValueError: If ``task`` is not a task of that version.
    """
    found = tuple(s for s in SPLITS if s.task == task and s.version == version)
    if not found:
        tasks = {0: TASKS, 1: TASKS_V1}.get(version, ())
        raise ValueError(f"`task` must be one of {', '.join(tasks)} (suite v{version}), "
                         f"got {task!r}.")
    return found


#: The reference scores of ``python -m agents.suite_reference`` (package data).
REFERENCE_FILE = "suite_reference.json"
_REFERENCES: dict[str, Any] = {}


def references() -> dict[str, Any]:
    """The measured reference JSON (``gear_env/suite_reference.json``), read once.

    ``references()["references"][env_id]`` holds ``no_control``, ``random``, ``best``
    (the best classical controller's name), ``best_regular_fraction`` and ``open``;
    ``references()["splits"][env_id][controller]`` every controller's measurement.
    """
    if not _REFERENCES:
        from importlib.resources import files

        _REFERENCES.update(json.loads(files("gear_env").joinpath(REFERENCE_FILE).read_text()))
    return _REFERENCES


def normalized_score(env_id: str, regular_fraction: float) -> float:
    """The suite's score of a closed-loop regular fraction on split ``env_id``.

    Suite v1 (a ``-v1`` id): ``score = (m − m_nc) / max(m_ceiling − m_nc, 1 / 20)``, 0 is
    no control and 1 the split's privileged ceiling (``Split.ceiling``), both measured
    over 20 episodes by ``python -m agents.feasibility`` (``references()["v1"]``).

    Suite v0: ``score = (m − m_nc) / max(m_best − m_nc, 1 / episodes)``: 0 is no control's
    regular fraction on that split and 1 the best classical controller's (both from
    the reference JSON, measured over ``episodes`` = 10 episodes from the split's
    ``eval_seed``). The degenerate case: where the best classical controller beats no
    control by less than one episode in ``episodes`` (on this suite: Plant, where
    nothing classical regularises), the gap is floored at ``1 / episodes``, so the score
    counts the episodes gained over no control instead of dividing by ~0. The score is
    not clipped (``agents.benchmark`` clips its aggregate inputs).

    Raises:
        ValueError: If ``env_id`` is not a suite id or ``regular_fraction`` is not a
            number in [0, 1].
    """
    from gear_env import _validate as v

    split = get(env_id)
    m = v.in_range("regular_fraction", regular_fraction, 0.0, 1.0)
    data = references()
    if split.version == 1:
        data = data.get("v1", {"references": {}, "episodes": 20})
    ref = data["references"].get(env_id)
    if ref is None:
        raise ValueError(f"`env_id` {env_id!r} has no reference scores in {REFERENCE_FILE}; "
                         f"run python -m agents.suite_reference --resume.")
    base = float(ref["no_control"])
    top = ref["ceiling_regular_fraction"] if split.version == 1 else ref["best_regular_fraction"]
    gap = max(float(top) - base, 1.0 / int(data["episodes"]))
    return (m - base) / gap


def register_all() -> None:
    """Register every split with Gymnasium (idempotent; done on ``import gear_env``)."""
    from gymnasium.envs.registration import register, registry

    from gear_env._compat import vector_registration

    for s in SPLITS:
        if s.id not in registry:
            register(
                id=s.id,
                entry_point=ENTRY_POINT,
                **vector_registration(VECTOR_ENTRY_POINT),
                max_episode_steps=EPISODE_STEPS,
                kwargs=dict(s.kwargs),
            )


# ----------------------------------------------------------------------------------
# gear-env suite
# ----------------------------------------------------------------------------------


def _suite(args) -> int:
    if args.json:
        sys.stdout.write(json.dumps([s.as_dict() for s in SPLITS], allow_nan=False) + "\n")
        return 0
    width = max(len(s.id) for s in SPLITS)
    print(f"{'id':<{width}}  {'tier':<15}  {'split':<17}  {'ceiling':<15}  varies")
    for s in SPLITS:
        d = s.as_dict()
        print(f"{s.id:<{width}}  {s.tier:<15}  {s.split:<17}  {d['ceiling'] or '—':<15}  "
              f"{s.varies}")
    return 0


def register(subparsers) -> None:
    """Add the ``suite`` subcommand to ``gear-env``."""
    p = subparsers.add_parser(
        "suite",
        help="list the benchmark's registered tasks and their train/test splits",
        description=(
            "List every registered suite id with its task, split and what varies. Each id "
            "works with gymnasium.make as it is: its registered defaults are the task."
        ),
    )
    p.add_argument("--json", action="store_true",
                   help='print a JSON list of {"id", "task", "split", "description", "version", '
                        '"tier", "ceiling", "model", "generalisation"}')
    p.set_defaults(func=_suite)
