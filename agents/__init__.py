"""Baselines for ``gear_env/HelicalGear-v0``: classical controllers, SB3 training, evaluation.

- :mod:`agents.controllers`: no-control, random, constant, max-damping and
  delayed-feedback (``observation``: they read the observation only), static-detuning
  and ogy (``privileged``: they read the model, OGY the true state too), each with SB3's
  ``predict`` protocol and a ``reads`` attribute.
- :mod:`agents.envs`: env ids, seeds, ``--env-kwargs`` parsing, ``make_env``.
- :mod:`agents.training`: ``train(algo, ...)``, the whole of ``train.py``.
- :mod:`agents.evaluate`: ``evaluate(agent, ...)`` and ``python -m agents.evaluate``.
- :mod:`agents.benchmark`: ``python -m agents.benchmark --out docs/results``, over
  :mod:`agents.jobs` (the grid of jobs) and :mod:`agents.report` (the results page).

Importing ``agents`` is cheap: torch and stable-baselines3 load only when training or
loading a model.
"""

from agents.controllers import CONTROLLER_NAMES, EnvInfo, make_controller

__all__ = ["CONTROLLER_NAMES", "EnvInfo", "make_controller"]
