"""The constrained-versus-shaping comparison: sweeps of training runs, metrics, tables, plots.

* :mod:`~rarl_safe.experiments.profiles`: the ``smoke`` / ``quick`` / ``paper`` grids and
  budgets;
* :mod:`~rarl_safe.experiments.sweep`: independent runs on local worker processes or Ray, with
  resume, retries and a failures report (``rarl-safe compare``);
* :mod:`~rarl_safe.experiments.metrics`, :mod:`~rarl_safe.experiments.stats`,
  :mod:`~rarl_safe.experiments.tables`, :mod:`~rarl_safe.experiments.plots`,
  :mod:`~rarl_safe.experiments.report`: everything after training, read only from the runs'
  ``result.json`` files (``rarl-safe report``).

Documentation: docs/compare.md.
"""
