"""The RGBD camera of the simulated robot: people as ``HumanFigure``s, doors as segments, the
camera engineer's ``render_rgbd`` for the image, JPEG compression (OpenCV) for the message.

``services.hw_bridge.camera`` is imported lazily: where it is missing, ``render_frame`` returns
None and the node publishes no rgbd (saying so once).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from shared.msgs import RGBDFrame
from shared.msgs.base import Pose2D

if TYPE_CHECKING:
    from services.hw_bridge.core_world import World


class _CameraState:
    def __init__(self, world: World) -> None:
        from services.hw_bridge import camera as cam_mod

        c = world.cfg.camera
        self.mod = cam_mod
        self.model = cam_mod.CameraModel(
            c.width, c.height, c.hfov_deg, c.min_depth_m, c.max_depth_m, c.mount_height_m
        )
        self.scenes: dict[str, object] = {}

    def scene(self, world: World, fid: str):
        s = self.scenes.get(fid)
        if s is None:
            f = world.floors[fid]
            s = self.mod.CameraScene(f.blocked, f.resolution_m, f.origin_xy, car_mask=f.car_mask)
            self.scenes[fid] = s
        return s


def camera_available() -> bool:
    try:
        from services.hw_bridge import camera  # noqa: F401
    except ImportError:
        return False
    return True


def figures(world: World, floor_id: str) -> list:
    from services.hw_bridge.camera import HumanFigure

    return [
        HumanFigure(
            p.id, x, y, p.yaw, p.height_m, p.shirt_rgb, p.pants_rgb, p.skin_rgb, p.gait_phase
        )
        for p, x, y in world.visible_people(floor_id)
    ]


def lanterns(world: World, floor_id: str) -> list:
    """The hall lantern of every car stop on the floor, lit where the car stands with its door
    not closed (``Car.lantern``)."""
    from services.hw_bridge.camera import LanternBox

    out = []
    for eid, stop in world.floors[floor_id].cars.items():
        car = world.cars[eid]
        x, y, z = stop.door.lantern_xyz
        nx, ny = stop.door.inward_normal
        out.append(
            LanternBox(
                x,
                y,
                z,
                stop.door.along,
                (-nx, -ny),
                car.lantern() if car.at_floor == floor_id else 0,
            )
        )
    return out


def door_lines(world: World, floor_id: str) -> np.ndarray:
    """(M, 2, 2) the door line of every car stop on the floor."""
    stops = world.floors[floor_id].cars.values()
    return np.array([[s.door.left, s.door.right] for s in stops], float).reshape(-1, 2, 2)


def render_raw(
    world: World, robot: str
) -> tuple[np.ndarray, np.ndarray, tuple[float, float, float, float]] | None:
    """(rgb uint8 HxWx3, depth [mm] uint16 HxW, (fx, fy, cx, cy)) of the robot's camera, or None."""
    if not world.cfg.camera.enabled or not camera_available():
        return None
    if world._camera is None:
        world._camera = _CameraState(world)
    cs: _CameraState = world._camera
    st = world.robot_state(robot)
    mx, my, myaw = world.cfg.camera.mount
    cy_, sy_ = math.cos(st.yaw), math.sin(st.yaw)
    pose = (st.x + cy_ * mx - sy_ * my, st.y + sy_ * mx + cy_ * my, st.yaw + myaw)
    rgb, depth = cs.mod.render_rgbd(
        cs.scene(world, st.floor_id),
        pose,
        figures(world, st.floor_id),
        world.door_segments(st.floor_id),
        cs.model,
        world.rng,
        lanterns=lanterns(world, st.floor_id),
        door_lines=door_lines(world, st.floor_id),
    )
    return rgb, np.ascontiguousarray(depth, dtype=np.uint16), cs.model.intrinsics()


def render_frame(world: World, robot: str) -> RGBDFrame | None:
    raw = render_raw(world, robot)
    if raw is None:
        return None
    rgb, depth, (fx, fy, cx, cy) = raw
    c = world.cfg.camera
    return RGBDFrame(
        header=world._header(robot, "camera"),
        width=c.width,
        height=c.height,
        rgb_jpeg=encode_jpeg(rgb, c.jpeg_quality),
        depth_mm=depth,
        fx=fx,
        fy=fy,
        cx=cx,
        cy=cy,
        mount=Pose2D(*c.mount),
        mount_height_m=c.mount_height_m,
    )


def encode_jpeg(rgb: np.ndarray, quality: int) -> bytes:
    import cv2

    ok, buf = cv2.imencode(
        ".jpg", np.ascontiguousarray(rgb[..., ::-1]), [cv2.IMWRITE_JPEG_QUALITY, int(quality)]
    )
    if not ok:
        raise RuntimeError("JPEG encoding failed")
    return buf.tobytes()
