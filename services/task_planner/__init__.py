"""task_planner: the hierarchical elevator-riding state machine (paper section III.A)."""
