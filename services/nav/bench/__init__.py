"""Evaluation of nav: its `liftnav bench` part (run.py) and scripted scenarios. Runtime
modules never import this package."""
