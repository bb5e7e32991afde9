"""The simulated world across a simulator restart: a real building does not reset when the
robot's bridge process restarts, so neither does the simulated one. ``save`` pickles what
changes as the world runs (time, cars, people, robots, weather, the RNG) and leaves out what
the building file and sim file rebuild (floors, ray casters, route planners); ``load`` puts it
back into a world built from the same files. Written atomically every ``PERIOD_S`` of wall
time (about 20 kB, half a millisecond): a restart loses at most that much. At a second, the
world went back past the robot leaving a car: the car then left with it while nav believed it
was out.
"""

from __future__ import annotations

import logging
import os
import pickle
from pathlib import Path

from services.hw_bridge.core_world import World

log = logging.getLogger("liftnav.hw_bridge")
VERSION = 1
PERIOD_S = 0.1
_WORLD_STATIC = {"building", "cfg", "floors", "lidar", "crowd", "log", "_camera"}
# static, rebuilt from the files; ``grids`` alone pickles to 36 MB (65 ms a save)
_CROWD_STATIC = {"floors", "cars", "cfg", "planners", "grids"}


def dynamic_state(world: World) -> dict:
    return {
        "version": VERSION,
        "building": world.building.name,
        "world": {k: v for k, v in world.__dict__.items() if k not in _WORLD_STATIC},
        "crowd": {k: v for k, v in world.crowd.__dict__.items() if k not in _CROWD_STATIC},
    }


def save(world: World, path: Path) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        tmp.write_bytes(pickle.dumps(dynamic_state(world), protocol=pickle.HIGHEST_PROTOCOL))
        os.replace(tmp, path)
    except OSError as exc:
        log.warning("cannot save the world to %s: %s", path, exc)


def load(world: World, path: Path) -> bool:
    """Restore a saved world into ``world`` (built from the same files); False if there is none
    or it does not fit (another building, another version: said in the log)."""
    if not path.exists():
        return False
    try:
        state = pickle.loads(path.read_bytes())  # our own file, in our own run folder
        if state.get("version") != VERSION or state.get("building") != world.building.name:
            raise ValueError(
                f"a version {state.get('version')} checkpoint of {state.get('building')!r}"
            )
        world.__dict__.update(state["world"])
        world.crowd.__dict__.update(state["crowd"])
        world.crowd.cars = world.cars
    except (
        OSError,
        ValueError,
        KeyError,
        TypeError,
        AttributeError,
        pickle.UnpicklingError,
        EOFError,
    ) as exc:
        log.warning("world checkpoint %s not used: %s", path, exc)
        return False
    return True
