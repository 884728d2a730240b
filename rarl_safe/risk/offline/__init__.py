"""What runs once, offline: labelled SUMO rollouts (``collect``, ``labels``), fitting
(``fit``, ``sequence_calibration``, ``real_calibration``), evaluation (``evaluate``, the
``rarl-safe risk-eval`` command; ``ablation``, ``particle_search``, ``context_eval``,
``evaluate_replay`` on recorded scenes), their ``metrics``, ``reliability_plots`` and
``provenance`` (the date and commit a run records). Nothing here runs in a control step; the runtime
estimator (``rarl_safe.risk``) does not import it. May import SUMO (only when a rollout runs).
"""
