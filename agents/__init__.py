"""Baselines for ``gear_env/HelicalGear-v0``: classical controllers, SB3 training, evaluation.

- :mod:`agents.controllers`: no-control, random, constant, static-detuning, max-damping
  and delayed-feedback, each with SB3's ``predict`` protocol.
- :mod:`agents.training`: ``train(algo, ...)``, the whole of ``train.py``.
- :mod:`agents.evaluate`: ``evaluate(agent, ...)`` and ``python -m agents.evaluate``.
- :mod:`agents.benchmark`: ``python -m agents.benchmark --out docs/results``.

Importing ``agents`` is cheap: torch and stable-baselines3 load only when training or
loading a model.
"""

from agents.controllers import CONTROLLER_NAMES, EnvInfo, make_controller

__all__ = ["CONTROLLER_NAMES", "EnvInfo", "make_controller"]
