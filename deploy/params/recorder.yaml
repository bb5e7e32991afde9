# Recorder parameters (services/recorder/config.py documents every field).
output_dir: runs/recordings
prefix: liftnav
key_expr: liftnav/**
compression: lz4
chunk_size_bytes: 262144
flush_interval_s: 0.25
rotate_size_mb: 512
rotate_duration_s: 600
queue_max_msgs: 200000
queue_max_mb: 512
min_free_mb: 256
keep_total_mb: 20480
keep_days: 30
fsync: false
stats_period_s: 5.0
