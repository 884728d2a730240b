"""Pieces shared by the learners (GAE, normalisers, Lagrange multipliers, networks, rollout
storage, config loading); each lives once here."""
