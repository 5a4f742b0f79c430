"""Perception and hazard localization: colour detectors, bearing/range geometry, multi-view fusion."""
