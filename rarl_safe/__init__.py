"""rarl-safe: a risk-adaptive safety shield for multi-agent RL on autonomous vehicles."""

__version__ = "0.1.0"
