"""The benchmark protocol: ``python -m agents.benchmark`` (its ``__main__``), by role.

- :mod:`agents.benchmark.driver`: ``run_benchmark`` (jobs → report) and the CLI;
- :mod:`agents.benchmark.jobs`: tasks as data, the grid of jobs, ``run_job``;
- :mod:`agents.benchmark.report`: scores, rliable aggregates, results.json, RESULTS.md, figures;
- :mod:`agents.benchmark.stats`: rliable's IQM, mean and optimality gap with CIs;
- :mod:`agents.benchmark.curves`: the learning curves (checkpoint budgets, their IQM);
- :mod:`agents.benchmark.feasibility`: the feasibility map (``python -m agents.feasibility``);
- :mod:`agents.benchmark.suite_reference`: the suite's published reference scores
  (``python -m agents.suite_reference``).

The top layer of ``agents``: it uses the judge, the controllers and the learning layer;
nothing imports it but the CLI aliases. Importing this package imports none of them.
"""
