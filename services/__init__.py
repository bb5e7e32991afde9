"""liftnav services: one package per process."""
