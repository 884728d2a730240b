"""Multi-agent learners: RARL (DRARL, RARL-AC), MAPPO-L, MACPO, Bi-AC and MAPPO.

Layout (docs/learners/index.md has the full picture):

* ``base.py``: the :class:`~rarl_safe.learners.base.Algorithm` interface the trainer drives
  (``act(AgentBatch, deterministic) -> ActOutput(actions, extras)``,
  ``record(Transition)``, ``ready_to_update()``, ``update() -> dict[str, float]``,
  ``predict_context``, ``state_dict()/load_state_dict()``, ``collect_steps``), the shared
  :class:`~rarl_safe.learners.base.CommonConfig` fields and the
  :class:`~rarl_safe.learners.base.EnvSpec` handed to every method.
* ``registry.py``: ``METHODS`` (contract C2 order) and method id -> module; each method module
  exposes ``ALGORITHM`` and ``CONFIG``.
* ``common/``: ``gae.py`` (GAE, lambda-returns, over rows with agent keys),
  ``normalise.py`` (running mean/std; observation and value normalisers), ``lagrange.py``
  (projected-gradient and PID Lagrange multipliers with an upper bound), ``networks.py``
  (orthogonal init, MLP, Gaussian/categorical actors with joint log-probabilities, critics,
  the auxiliary ``ContextHead``), ``storage.py`` (on-policy rollout storage for agents that
  enter and leave), ``config.py`` (TOML defaults in ``configs/<method>.toml`` + overrides,
  unknown keys rejected), ``onpolicy.py`` (``OnPolicyBase``/``OnPolicyConfig``: the actor,
  critics, normalisers, storage, rollout preparation and PPO surrogate of the on-policy
  methods).
* ``run.py``: contract C2 (``RunSpec``, ``train_run``, the in-process trainer);
  ``parallel.py``: rollouts from several SUMO processes; ``rollout.py``: environments and
  the step -> ``Transition`` collector; ``evaluation.py``: the evaluation metrics;
  ``toy.py``: a tiny constrained multi-agent task with a known optimum (no SUMO).
  ``rarl-safe train`` (``rarl_safe/commands/train.py``) runs one ``RunSpec``.
* Methods: ``mappo.py``, ``mappo_lagrangian.py``, ``biac.py`` (this session), ``rarl/``
  and ``macpo.py`` (the RARL session).
"""

from rarl_safe.learners.registry import METHODS

__all__ = ["METHODS"]
