"""Batch benchmarks over suites of generated problems (``tentacle bench``).

Modules, one job each:

- :mod:`planner.bench.suite`: suite files and seeded problem generation
  (:func:`~planner.bench.suite.load_suite`, :func:`~planner.bench.suite.generate`,
  :func:`~planner.bench.suite.write_problem`);
- :mod:`planner.bench.draw`: one seeded draw of a problem's scene mapping from its family;
- :mod:`planner.bench.wellposed`: the well-posedness check of a drawn problem
  (:func:`~planner.bench.wellposed.check_problem`);
- :mod:`planner.bench.baselines`: the planner configurations compared and the record of
  a run (:data:`~planner.bench.baselines.PLANNERS`, :class:`~planner.bench.baselines.RunRecord`,
  :class:`~planner.bench.baselines.BenchStatus`);
- :mod:`planner.bench.metrics`: path measures (pure functions);
- :mod:`planner.bench.runner`: worker processes with hard timeouts, JSONL results, resume
  (:func:`~planner.bench.runner.run_local`, :class:`~planner.bench.runner.ResultsFile`);
- :mod:`planner.bench.ray_backend`: the same on a Ray cluster (optional extra ``ray``);
- :mod:`planner.bench.ompl_log`: OMPL benchmark logs for ``ompl_benchmark_statistics``
  and Planner Arena;
- :mod:`planner.bench.report`: statistics, the Markdown summary, figures;
- :mod:`planner.cli.bench`: the command.

Example (a tiny run of the shipped suite)::

    tentacle bench benchmarks/suites/continuum.yaml -o /tmp/bench --limit 1 --jobs 2
"""
