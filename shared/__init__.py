"""liftnav's common library: messages, codec, keys, bus, clock, building files, logs, health."""
