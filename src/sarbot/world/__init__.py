"""World models: the scenario format, built-in scenarios, 2D geometry of a scenario and its ground-truth raster."""
