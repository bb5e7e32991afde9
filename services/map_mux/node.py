"""map_mux node: one per building, serving every robot's map (ARCHITECTURE section 2).

Reads   ``liftnav/*/elevator/floor``            FloorState (a non-empty floor_id sets the
                                                robot's floor)
Writes  ``liftnav/<robot>/map``                 OccupancyGrid, the moment that robot's floor changes
Serves  ``liftnav/<robot>/map`` (``liftnav/*/map``)  the robot's current map; no reply while unknown
        ``liftnav/building/<b>/map/<floor>``     OccupancyGrid (``.../map/*``: every floor)
        ``liftnav/building/<b>/transform/<floor>`` FloorTransform floor -> reference floor
Health  ``liftnav/health/map_mux/<b>``          degraded (with detail) while a map failed to load,
        a floor has no transform or a robot reports a floor with no map.
"""

from __future__ import annotations

import logging
import threading
from pathlib import Path

import numpy as np

from services.map_mux.alignment import BuildingFrames, align_floors, load_alignment, sidecar_path
from services.map_mux.config import MapMuxConfig
from services.map_mux.core_align import AlignmentError
from services.map_mux.core_mux import MapMux, transform_message
from services.map_mux.spec import SPEC
from shared import keys
from shared.building import Building, BuildingError, load_building
from shared.bus import Bus
from shared.clock import Clock, WallClock
from shared.codec import encode
from shared.msgs import FloorState
from shared.node import Node
from shared.service import ServiceContext

log = logging.getLogger("liftnav.map_mux")


def build(ctx: ServiceContext) -> MapMuxNode:
    return MapMuxNode(ctx.bus, ctx.args.building, ctx.config, ctx.clock)


class MapMuxNode:
    def __init__(
        self,
        bus: Bus,
        building_path: str | Path,
        config: MapMuxConfig | None = None,
        clock: Clock | None = None,
    ) -> None:
        self.building: Building = load_building(building_path)
        self.building_path = Path(building_path)
        self.config = config or MapMuxConfig()
        self.clock = clock or WallClock()
        self.node = Node.for_spec(SPEC, bus, clock=self.clock, building=self.building.name)
        self.mux = MapMux(self.building.name, require_confirmed=self.config.require_confirmed)
        self._lock = threading.Lock()

    # -- loading ------------------------------------------------------------------------------
    def load(self) -> None:
        """Load and encode every floor's map, then every floor's transform to the reference."""
        b, now = self.building, self.clock.now_ns()
        for fid in b.floor_ids_by_level():
            try:
                self.mux.add_map(b.name, fid, b.load_map(fid), now)
            except (BuildingError, OSError, ValueError) as exc:
                self.mux.load_errors[fid] = str(exc).splitlines()[0]
        frames = self._stored_frames()
        rng = np.random.default_rng(self.config.seed)
        for fid in b.floor_ids_by_level():
            link = frames.to_reference.get(fid)
            if fid == b.reference_floor:
                t, rms, method = (0.0, 0.0, 0.0), 0.0, "reference"
            elif link is not None:
                t, rms, method = link.transform.as_tuple(), link.rms_m, f"sidecar:{link.method}"
            elif b.floors[fid].to_reference is not None:
                t, rms, method = b.floors[fid].to_reference.as_tuple(), 0.0, "building_file"
            else:
                try:
                    r = align_floors(
                        b,
                        fid,
                        b.reference_floor,
                        self.config.startup_align_method,
                        rng,
                        self.config.align,
                    )
                except (AlignmentError, BuildingError, OSError, ValueError) as exc:
                    self.mux.transform_errors[fid] = str(exc).splitlines()[0]
                    continue
                t, rms, method = r.transform.as_tuple(), r.rms_m, r.method
            self.mux.transforms[fid] = encode(
                transform_message(b.name, fid, b.reference_floor, *t, rms, method, now)
            )
        log.info(
            "building %s: %d/%d floor maps, %d transforms loaded",
            b.name,
            len(self.mux.maps),
            len(b.floors),
            len(self.mux.transforms),
        )

    def _stored_frames(self) -> BuildingFrames:
        path = (
            Path(self.config.alignment_file)
            if self.config.alignment_file
            else sidecar_path(self.building_path)
        )
        if not path.exists():
            if self.config.alignment_file:
                self.mux.transform_errors["*"] = f"alignment file {path} not found"
            return BuildingFrames(self.building.reference_floor)
        try:
            return load_alignment(path, self.building)
        except AlignmentError as exc:
            self.mux.transform_errors["*"] = str(exc)
            return BuildingFrames(self.building.reference_floor)

    # -- wiring -------------------------------------------------------------------------------
    def activate(self) -> None:
        self.load()
        b = self.building.name
        self.node.serve(keys.robot_map_all(), None, self._serve_robot_map)
        self.node.serve(
            keys.building_maps(b),
            None,
            lambda k, _: self._serve_table(k, self.mux.maps, lambda f: keys.building_map(b, f)),
        )
        self.node.serve(
            keys.building_transforms(b),
            None,
            lambda k, _: self._serve_table(
                k, self.mux.transforms, lambda f: keys.building_transform(b, f)
            ),
        )
        self.node.subscribe(keys.elevator_floor_all(), FloorState, self._on_floor)
        self.node.activate()
        self._update_health()
        self.node.tick(force=True)

    def _on_floor(self, key: str, msg: FloorState) -> None:
        robot = keys.robot_from_key(key) or msg.header.robot
        if not robot:
            return
        if self.config.robots and robot not in self.config.robots:
            self._unknown_robot(robot)
            return
        with self._lock:
            payload = self.mux.on_floor(robot, msg.floor_id, msg.confirmed)
            if payload is not None:
                self.node.publish(keys.robot_map(robot), payload)  # type: ignore[arg-type]  # pre-encoded bytes
                log.info("robot %s on floor %s: map published", robot, msg.floor_id)

    def _unknown_robot(self, robot: str) -> None:
        """A FloorState of a robot the deployment does not list: no map for it (counted; the
        first one is said)."""
        if not self.node.stats.dropped["unknown_robot"]:  # (one counter: ids cost nothing)
            log.warning("robot %s is not one of the deployment's robots: no map for it", robot)
        self.node.stats.dropped["unknown_robot"] += 1

    def _serve_robot_map(self, key: str, _req: object) -> object:
        """One robot's map, or every known robot's for a wildcard; nothing while the floor is
        unknown."""
        with self._lock:
            if "*" in key.split("?")[0]:
                return [
                    (keys.robot_map(r), self.mux.robot_payload(r)) for r in self.mux.known_robots()
                ]
            return self.mux.robot_payload(keys.robot_from_key(key))

    @staticmethod
    def _serve_table(key: str, table: dict[str, bytes], key_of) -> object:
        floor = key.split("?")[0].rsplit("/", 1)[-1]
        if "*" in floor:
            return [(key_of(f), p) for f, p in table.items()]
        return table.get(floor)

    # -- lifecycle ----------------------------------------------------------------------------
    def _update_health(self) -> None:
        problems = self.mux.problems()
        self.node.stats.set_status("degraded" if problems else "ok", "; ".join(problems))

    def tick(self) -> None:
        self._update_health()
        self.node.tick()

    def close(self) -> None:
        self.node.close()
