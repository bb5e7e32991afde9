"""map_mux's service spec: one per building, every floor's map to every robot."""

from __future__ import annotations

from shared import keys
from shared.ports import Ports
from shared.service import ROBOTS_FLAG_HELP, Flag, ServiceSpec, robots_field

SPEC = ServiceSpec(
    name="map_mux",
    summary="serve every floor's map and transform to every robot of a building",
    config="services.map_mux.config:MapMuxConfig",
    build="services.map_mux.node:build",
    ports=Ports(
        subscribes=(keys.elevator_floor_all,),
        publishes=(keys.robot_map_all,),
        serves=(keys.robot_map_all, keys.building_maps, keys.building_transforms),
    ),
    building="required",
    per_robot=False,
    flags=(Flag("--robots", ROBOTS_FLAG_HELP, to_fields=robots_field),),
    period_s=0.2,
)
