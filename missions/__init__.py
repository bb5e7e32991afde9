"""Whole-system runs: `liftnav demo`, the mission bench and the reports they write. The
process graph comes from the deployment files under deploy/."""
