"""Benchmarks of the shared library (`liftnav bench bus`, `liftnav bench cli`)."""
