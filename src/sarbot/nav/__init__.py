"""Navigation and planning: costmap, global planners, local planner (DWA), recovery behaviours, navigator."""
