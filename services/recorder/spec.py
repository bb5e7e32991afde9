"""The recorder's service spec: every key under ``key_expr`` (default ``liftnav/**``) to MCAP."""

from __future__ import annotations

from shared import keys
from shared.ports import Ports
from shared.service import Flag, ServiceSpec

SPEC = ServiceSpec(
    name="recorder",
    summary="record liftnav/** to rotating MCAP files",
    config="services.recorder.config:RecorderConfig",
    build="services.recorder.node:build",
    ports=Ports(subscribes=(keys.all_keys,)),
    flags=(
        Flag("--output-dir", "override output_dir of the config", field="output_dir"),
        Flag("--key-expr", "override key_expr of the config", field="key_expr"),
    ),
    period_s=0.2,
)
