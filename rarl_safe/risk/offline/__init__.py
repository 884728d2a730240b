"""What runs once, offline: labelled SUMO rollouts (``collect``, ``labels``), fitting
(``fit``, ``sequence_calibration``), evaluation (``evaluate``, the
``rarl-safe risk-eval`` command; ``ablation``, ``context_eval``, ``evaluate_replay`` on
recorded scenes) and their ``metrics``. Nothing here runs in a control step; the runtime
estimator (``rarl_safe.risk``) does not import it. May import SUMO (only when a rollout runs).
"""
