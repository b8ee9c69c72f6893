"""Classical chaos controllers for ``gear_env/HelicalGear-v0``, with SB3's ``predict`` protocol.

Every controller has ``predict(observation, state=None, episode_start=None,
deterministic=False) -> (actions, None)``, so ``stable_baselines3.common.evaluation.
evaluate_policy`` and ``agents.evaluate`` score it exactly like a trained model. A batch
of observations (n, obs_dim) gives a batch of actions (n, act_dim); one observation gives
one action.

========================  ====================  =========================================
name                      reads                 what it does
========================  ====================  =========================================
``no-control``            observation           the action that applies no control
                                                (Ω = ω0, Δξ = 0)
``random``                observation           uniform actions from a seeded generator
``constant``              observation           one given action
``static-detuning``       model                 the smallest constant detuning (or
                                                damping) whose finite-time Lyapunov
                                                exponent is negative, found with
                                                ``gear_env.analysis.finite_time_lyapunov``
                                                and cached
``max-damping``           observation           the largest added mesh damping the env
                                                allows
``delayed-feedback``      observation           Pyragas control on the Poincaré samples,
                                                u = K (x13[k−p] − x13[k])
``best-constant``         observation           the best constant of a grid, chosen on
                                                the train split
``ogy-delay``             observation           data-driven OGY in delay coordinates of
                                                the observed x13, identified on the train
                                                split
``extremum-seeking``      observation           perturbation extremum seeking of the
                                                detuning on the observed dispersion
``ogy``                   model+true state      OGY: small kicks that put the full
                                                14-state on the stable manifold of an
                                                unstable periodic orbit when it comes
                                                near (``gear_env.analysis.upo``)
``ogy-saturated``         model+true state      OGY with kicks beyond the band clipped
                                                to it instead of skipped
``lqr``                   model+true state      periodic LQR on all 14 states around the
                                                nominal model's unstable orbit
``oracle``                model+true state+     periodic LQR designed per episode on the
                          true plant            episode's true drawn plant and ω0
``lqr-ekf``               model                 ``lqr``'s law on an extended-Kalman-filter
                                                estimate of the 14-state from the
                                                observed x13 (the model's LQG)
========================  ====================  =========================================

The package is split by what a controller reads (``reads``, one of ``READS``; the
registry ``CONTROLLER_READS`` by name, and ``describe()`` carries it):
:mod:`agents.controllers.observation` holds the controllers that read only the
observation (and, through the optional ``on_reset(info)`` hook that ``agents.evaluate``
calls, the reset ``info``), decoding it with :class:`EnvInfo`, which takes the
observation layout from the env itself; :mod:`agents.controllers.privileged` the
model-based ones (``static-detuning``; ``ogy`` also reads the env's full 14-state).
:mod:`agents.controllers.ceilings` the privileged ceilings that define a suite split's
score of 1 (``ogy-saturated``, ``lqr``, ``oracle``). :mod:`agents.controllers.base`
holds :class:`Controller` and :class:`EnvInfo`.
"""

from __future__ import annotations

import inspect

from agents.controllers.base import READS, Controller, EnvInfo
from agents.controllers.best_constant import BestConstant
from agents.controllers.ceilings import CLASSES as CEILINGS
from agents.controllers.ceilings import LQR, PlantOracle, SaturatedOGY
from agents.controllers.extremum_seeking import ExtremumSeeking
from agents.controllers.lqr_ekf import EKFLQR
from agents.controllers.observation import (
    ConstantController,
    DelayedFeedback,
    MaxDamping,
    NoControl,
    RandomController,
)
from agents.controllers.ogy_delay import OGYDelay
from agents.controllers.privileged import (
    OGY,
    OGY_PERIODS,
    OGY_RADIUS,
    OGYDesign,
    StaticDetuning,
    clear_ogy_cache,
    clear_static_cache,
    ogy_design,
    static_design,
)
from gear_env import _validate as v

#: The controllers by CLI name, in the order of the suite tables.
REGISTRY: dict[str, type[Controller]] = {
    "no-control": NoControl,
    "random": RandomController,
    "constant": ConstantController,
    "static-detuning": StaticDetuning,
    "max-damping": MaxDamping,
    "delayed-feedback": DelayedFeedback,
    # observation-only baselines, tuned on the train split
    "best-constant": BestConstant,
    "ogy-delay": OGYDelay,
    "extremum-seeking": ExtremumSeeking,
    "ogy": OGY,
    **CEILINGS,  # the privileged ceilings: ogy-saturated, lqr, oracle
    "lqr-ekf": EKFLQR,  # lqr's law on a Kalman estimate from the observed x13 (model only)
}
CONTROLLER_NAMES = tuple(REGISTRY)
#: The controllers that read the env's true state each step (built with ``env=``).
PRIVILEGED_NAMES = tuple(n for n, cls in REGISTRY.items() if "true state" in cls.reads)
#: What each controller reads (its class attribute ``reads``), by CLI name.
CONTROLLER_READS = {name: cls.reads for name, cls in REGISTRY.items()}

__all__ = [
    "BestConstant", "CONTROLLER_NAMES", "CONTROLLER_READS", "ConstantController", "Controller",
    "DelayedFeedback", "EKFLQR", "EnvInfo", "ExtremumSeeking", "LQR", "MaxDamping", "NoControl", "OGY",
    "OGYDelay", "OGYDesign", "OGY_PERIODS", "OGY_RADIUS", "PRIVILEGED_NAMES", "PlantOracle",
    "READS", "REGISTRY", "RandomController", "SaturatedOGY", "StaticDetuning", "clear_ogy_cache",
    "clear_static_cache", "make_controller", "ogy_design", "reads_of", "static_design",
]


def reads_of(name: str) -> str:
    """What the controller ``name`` reads (one of ``READS``)."""
    return REGISTRY[v.choice("agent", name, CONTROLLER_NAMES)].reads


def make_controller(name: str, info: EnvInfo, **options) -> Controller:
    """Build a classical controller by its CLI name.

    Args:
        name: One of ``CONTROLLER_NAMES``.
        info: The env, as :class:`EnvInfo`.
        **options: Keyword options of the class (``seed``, ``action``, ``gain``,
            ``delay``, ...).

    Returns:
        The controller.
    """
    cls = REGISTRY[v.choice("agent", name, CONTROLLER_NAMES)]
    takes = [k for k in inspect.signature(cls.__init__).parameters if k not in ("self", "info")]
    for key in options:
        if key not in takes:
            raise ValueError(f"`{key}` is not an option of agent {name!r}; expected one of "
                             f"{', '.join(takes) or 'none'}.")
    return cls(info, **options)
