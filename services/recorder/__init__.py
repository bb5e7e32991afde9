"""recorder: subscribes ``liftnav/**`` and writes every sample to rotating MCAP files."""
