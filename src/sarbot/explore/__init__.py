"""Frontier exploration: the reference's Algorithm 2, its baselines, and sarbot's strategies."""

from sarbot.explore import sweep as _sweep  # noqa: F401  (registers the "sweep" strategy)
