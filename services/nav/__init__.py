"""Navigation: AMCL localization, costmaps, global and local planners, floor switching."""
