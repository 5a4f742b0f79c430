"""Visualization and monitoring: map images, overlays, figures."""
