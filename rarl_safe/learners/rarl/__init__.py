"""RARL, the seed's risk-adaptive reinforcement learning, in two variants (docs/learners/rarl.md):

* :mod:`rarl_safe.learners.rarl.drarl`: DRARL, value-based (risk-augmented Q-learning with a
  replay buffer), method id ``"drarl"``;
* :mod:`rarl_safe.learners.rarl.rarl_ac`: RARL-AC, risk-adaptive actor-critic, id
  ``"rarl-ac"``;
* :mod:`rarl_safe.learners.rarl.shaping`: the reward pieces both share (the R_eff / R_safe
  split, the risk weight eta(r), the running risk estimate, potential-based shaping, the
  joint reward).
"""
