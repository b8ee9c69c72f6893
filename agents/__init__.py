"""Agents for ``gear_env``: classical controllers, SB3 training, the closed-loop judge, the benchmark.

The subpackages are layers; each imports only the layers below it (``LAYERS``, checked by
``tests/test_layout.py``, no import circle, deferred imports included):

- :mod:`agents.envs` (bottom): env ids, seeds, ``--env-kwargs`` parsing, ``make_env``;
- :mod:`agents.evaluation`: the closed-loop judge (``judge``), the KPIs (``kpis``) and
  ``evaluate`` over many seeds (``scores``), for any agent with SB3's ``predict`` or a
  plain callable ``obs -> action``;
- :mod:`agents.controllers` (the classical controllers, each with a ``reads``
  attribute; the observation-only ones that tune call the judge) and
  :mod:`agents.learning` (``train(algo, ...)``, the whole of ``train.py``; rewards; the
  zoo ymls; the registry of learned agents and what each read, ``learning.learned``):
  side by side, neither imports the other;
- :mod:`agents.hybrid`: learned agents on top of a classical controller (the residual
  ``ogy-delay+ppo``), which need both of the layer below;
- :mod:`agents.teaching` (beside ``agents.evaluate``; neither imports the other):
  learning from a controller (BC, DAgger, RLPD demonstrations) and ``train_agent``,
  which trains any learned agent by name;
- :mod:`agents.evaluate`: agents by name (``parse_agent``: a controller or ``sb3:DIR``,
  ``SB3Agent``) and ``python -m agents.evaluate``;
- :mod:`agents.benchmark` (top): ``python -m agents.benchmark --out docs/results``, over
  ``jobs`` (the grid of jobs), ``report`` (the results page), ``stats``, ``curves``,
  ``feasibility`` (with ``feasibility_twostage``, the two-stage env's map) and
  ``suite_reference``. ``agents.feasibility``, ``agents.feasibility_twostage`` and
  ``agents.suite_reference`` are the aliases of their CLIs.

Importing ``agents`` is cheap: numba, torch and stable-baselines3 load only when an
episode runs, a model is trained or one is loaded.
"""

from agents.controllers import CONTROLLER_NAMES, EnvInfo, make_controller

#: The layers of ``agents``, bottom first: a module imports only from its own layer or
#: the layers before it; the packages of one layer do not import each other.
LAYERS = (
    ("agents.envs",),
    ("agents.evaluation",),
    ("agents.controllers", "agents.learning"),
    ("agents.hybrid",),
    ("agents.evaluate", "agents.teaching"),
    ("agents.benchmark",),
    ("agents", "agents.feasibility", "agents.feasibility_twostage", "agents.suite_reference"),
)

__all__ = ["CONTROLLER_NAMES", "LAYERS", "EnvInfo", "make_controller"]
