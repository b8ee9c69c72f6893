"""Judging agents in the closed loop: the layer every controller and policy is scored by.

- :mod:`agents.evaluation.judge`: one episode (``run_episode``), its closed-loop twin
  (``ClosedLoopTwin``) and exponents, ``Episode``;
- :mod:`agents.evaluation.kpis`: the engineering KPIs of an episode from its replay;
- :mod:`agents.evaluation.scores`: ``evaluate`` (many seeds → ``EvaluationResult``) of
  any agent with SB3's ``predict``, or of a plain callable ``obs -> action``.

It imports only ``agents.envs`` and ``gear_env``: controllers that tune themselves call
``evaluate`` from here. Agents by name and the CLI are one layer up, ``agents.evaluate``.
"""
