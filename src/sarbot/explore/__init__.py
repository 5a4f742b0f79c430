"""Frontier exploration: the reference's Algorithm 2, its baselines, and sarbot's information-gain strategy."""
