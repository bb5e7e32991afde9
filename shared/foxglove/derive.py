"""liftnav messages -> Foxglove's well-known schemas: transforms, scans, grids, poses, images.

Pure functions over decoded liftnav messages (``shared.msgs``) returning ``foxglove.messages``
objects. Planar poses become 3D ones on z = 0 with a yaw quaternion. The camera's optical frame
follows the usual convention (z along the optical axis, x right, y down), which is what Foxglove
projects images and calibrations through; the mount frame ``<robot>/camera`` looks along +x.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import foxglove.messages as fm
import numpy as np

from shared.foxglove.channels import floor_frame, robot_frame
from shared.geometry import SE2
from shared.msgs import LaserScan, OccupancyGrid, Path, PoseEstimate, RGBDFrame

# Quaternion (x, y, z, w) of the optical frame in the camera mount frame: the optical z axis is
# the mount's +x, optical x is the mount's -y, optical y the mount's -z.
OPTICAL_IN_MOUNT = (-0.5, 0.5, -0.5, 0.5)

# Map cell colours (RGBA) by occupancy, as `liftnav sim snapshot` draws maps.
UNKNOWN_RGBA = (190, 190, 190, 255)
FREE_RGBA = (255, 255, 255, 255)
UNSURE_RGBA = (150, 150, 150, 255)
OCCUPIED_RGBA = (25, 25, 25, 255)


def timestamp(ns: int) -> fm.Timestamp:
    ns = max(0, int(ns))
    return fm.Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)


def yaw_quaternion(yaw: float) -> fm.Quaternion:
    return fm.Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def pose(x: float, y: float, yaw: float, z: float = 0.0) -> fm.Pose:
    return fm.Pose(position=fm.Vector3(x=x, y=y, z=z), orientation=yaw_quaternion(yaw))


def transform(
    parent: str,
    child: str,
    t: SE2,
    stamp_ns: int,
    z: float = 0.0,
    rotation: fm.Quaternion | None = None,
) -> fm.FrameTransform:
    return fm.FrameTransform(
        timestamp=timestamp(stamp_ns),
        parent_frame_id=parent,
        child_frame_id=child,
        translation=fm.Vector3(x=t.x, y=t.y, z=z),
        rotation=rotation or yaw_quaternion(t.yaw),
    )


def map_to_odom(map_base: SE2, odom_base: SE2) -> SE2:
    """The floor map -> odom transform that puts the odometry's base pose on nav's estimate."""
    return map_base @ odom_base.inverse()


def laser_scan(scan: LaserScan, robot: str) -> fm.LaserScan:
    """The scan in ``<robot>/laser``; beams with no return (inf, NaN, beyond range_max) are NaN."""
    r = np.asarray(scan.ranges, np.float64)
    r = np.where(np.isfinite(r) & (r <= scan.range_max) & (r >= scan.range_min), r, np.nan)
    n = len(r)
    return fm.LaserScan(
        timestamp=timestamp(scan.header.stamp_ns),
        frame_id=robot_frame(robot, "laser"),
        pose=pose(0.0, 0.0, 0.0),
        start_angle=scan.angle_min,
        end_angle=scan.angle_min + scan.angle_increment * max(n - 1, 0),
        ranges=r.tolist(),
        intensities=[],
    )


def mount_transforms(
    robot: str, stamp_ns: int, scan: LaserScan | None = None, frame: RGBDFrame | None = None
) -> list[fm.FrameTransform]:
    """base_link -> laser (from the scan's mount) and base_link -> camera -> camera_optical."""
    base = robot_frame(robot, "base_link")
    out = []
    if scan is not None:
        m = scan.mount
        out.append(transform(base, robot_frame(robot, "laser"), SE2(m.x, m.y, m.yaw), stamp_ns))
    if frame is not None:
        m = frame.mount
        cam = robot_frame(robot, "camera")
        out.append(transform(base, cam, SE2(m.x, m.y, m.yaw), stamp_ns, z=frame.mount_height_m))
        out.append(
            transform(
                cam,
                robot_frame(robot, "camera_optical"),
                SE2(),
                stamp_ns,
                rotation=fm.Quaternion(
                    x=OPTICAL_IN_MOUNT[0],
                    y=OPTICAL_IN_MOUNT[1],
                    z=OPTICAL_IN_MOUNT[2],
                    w=OPTICAL_IN_MOUNT[3],
                ),
            )
        )
    return out


def occupancy_rgba(data: np.ndarray) -> np.ndarray:
    """(H, W) int8 occupancy -> (H, W, 4) uint8 colours."""
    g = np.asarray(data, np.int16)
    out = np.empty(g.shape + (4,), np.uint8)
    out[...] = UNKNOWN_RGBA
    out[(g >= 0) & (g < 20)] = FREE_RGBA
    out[(g >= 20) & (g < 65)] = UNSURE_RGBA
    out[g >= 65] = OCCUPIED_RGBA
    return out


def grid(
    floor: str, data: np.ndarray, resolution_m: float, origin: Sequence[float], stamp_ns: int
) -> fm.Grid:
    """A floor map as a Grid in ``<floor>/map``: cells red, green, blue, alpha (uint8) and the
    occupancy (int8, -1 unknown .. 100); row 0 at the origin's y, as the map's row 0."""
    data = np.asarray(data)
    h, w = data.shape
    cells = np.empty((h, w, 5), np.uint8)
    cells[..., :4] = occupancy_rgba(data)
    cells[..., 4] = data.astype(np.int8).view(np.uint8)
    u8, i8 = fm.PackedElementFieldNumericType.Uint8, fm.PackedElementFieldNumericType.Int8
    fields = [
        fm.PackedElementField(name=n, offset=i, type=u8)
        for i, n in enumerate(("red", "green", "blue", "alpha"))
    ]
    fields.append(fm.PackedElementField(name="occupancy", offset=4, type=i8))
    ox, oy = float(origin[0]), float(origin[1])
    oyaw = float(origin[2]) if len(origin) > 2 else 0.0
    return fm.Grid(
        timestamp=timestamp(stamp_ns),
        frame_id=floor_frame(floor),
        pose=pose(ox, oy, oyaw, z=-0.02),
        column_count=w,
        cell_size=fm.Vector2(x=resolution_m, y=resolution_m),
        row_stride=5 * w,
        cell_stride=5,
        fields=fields,
        data=cells.tobytes(),
    )


def grid_of(msg: OccupancyGrid) -> fm.Grid:
    o = msg.origin
    return grid(msg.floor_id, msg.data, msg.resolution_m, (o.x, o.y, o.yaw), msg.header.stamp_ns)


def pose_in_frame(msg: PoseEstimate) -> fm.PoseInFrame:
    p = msg.pose
    return fm.PoseInFrame(
        timestamp=timestamp(msg.header.stamp_ns),
        frame_id=floor_frame(msg.floor_id),
        pose=pose(p.x, p.y, p.yaw),
    )


def poses_in_frame(msg: Path) -> fm.PosesInFrame:
    poses = np.asarray(msg.poses, float).reshape(-1, 3).tolist()
    return fm.PosesInFrame(
        timestamp=timestamp(msg.header.stamp_ns),
        frame_id=floor_frame(msg.floor_id),
        poses=[pose(x, y, yaw) for x, y, yaw in poses],
    )


def compressed_image(frame: RGBDFrame, robot: str) -> fm.CompressedImage:
    return fm.CompressedImage(
        timestamp=timestamp(frame.header.stamp_ns),
        frame_id=robot_frame(robot, "camera_optical"),
        data=frame.rgb_jpeg,
        format="jpeg",
    )


def depth_image(frame: RGBDFrame, robot: str) -> fm.RawImage:
    """The depth frame as a 16UC1 image [mm] (0 = no depth), little-endian rows."""
    d = np.ascontiguousarray(frame.depth_mm, dtype="<u2")
    h, w = d.shape if d.ndim == 2 else (0, 0)
    return fm.RawImage(
        timestamp=timestamp(frame.header.stamp_ns),
        frame_id=robot_frame(robot, "camera_optical"),
        width=w,
        height=h,
        encoding="16UC1",
        step=2 * w,
        data=d.tobytes(),
    )


def camera_calibration(frame: RGBDFrame, robot: str) -> fm.CameraCalibration:
    """Pinhole intrinsics of the colour image, no distortion."""
    fx, fy, cx, cy = frame.fx, frame.fy, frame.cx, frame.cy
    return fm.CameraCalibration(
        timestamp=timestamp(frame.header.stamp_ns),
        frame_id=robot_frame(robot, "camera_optical"),
        width=frame.width,
        height=frame.height,
        distortion_model="plumb_bob",
        D=[0.0] * 5,
        K=[fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
        R=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        P=[fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
    )
