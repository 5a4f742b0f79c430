"""sarbot: an autonomous search-and-rescue robot stack (simulation, SLAM, navigation, exploration, perception)."""

__version__ = "0.1.0"
