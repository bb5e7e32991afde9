"""Intel RealSense D4xx through ``pyrealsense2``: ``driver: realsense``.

pyrealsense2 is an optional extra (``pip install -e '.[realsense]'``), imported only when this
driver is configured; the rest of liftnav installs and runs without it. On each connection: a
pipeline with depth (Z16) and colour (BGR8) at the configured size and rate (and device serial,
if given), the depth scale from the first depth sensor, and ``rs.align(rs.stream.color)`` so the
depth image is in the colour camera's geometry; the colour stream's intrinsics go into the
message. Frames: depth converted to millimetres (uint16, 0 = no depth), colour JPEG-encoded, the
frame's millisecond time stamp mapped to host time (``DeviceClock``). A failed wait (no frame
within ``timeout_s``, a device pulled: the SDK raises RuntimeError) restarts the pipeline with
backoff.
"""

from __future__ import annotations

import importlib
from typing import Any

import numpy as np

from services.hw_bridge.drivers.driver_config import RealSenseConfig
from services.hw_bridge.drivers.link import DeviceError, StreamDriver
from services.hw_bridge.drivers.timefilter import DeviceClock
from shared.clock import Clock
from shared.msgs import RGBDFrame
from shared.msgs.base import Header, Pose2D


def import_pyrealsense2() -> Any:
    try:
        return importlib.import_module("pyrealsense2")
    except ImportError:
        raise DeviceError(
            "camera driver realsense needs pyrealsense2 (fix: pip install -e '.[realsense]')"
        ) from None


class _Pipeline:
    """The pipeline as the link's transport (``close`` stops it)."""

    def __init__(self, pipe: Any, profile: Any) -> None:
        self.pipe, self.profile = pipe, profile

    def close(self) -> None:
        try:
            self.pipe.stop()
        except RuntimeError:
            pass  # already stopped by the SDK after a disconnect


class RealSenseCamera(StreamDriver):
    role = "camera"
    driver = "realsense"

    def __init__(self, cfg: RealSenseConfig, clock: Clock, robot: str = "", rs: Any = None) -> None:
        self.cfg, self.clock, self.robot = cfg, clock, robot
        super().__init__(
            cfg.serial or "first D4xx",
            float(cfg.fps),
            cfg.timeout_s,
            backoff_s=(0.2, 1.0),
            clock=clock,
        )
        self.rs = rs if rs is not None else import_pyrealsense2()
        self.time = DeviceClock(wrap_bits=0, tick_s=1e-3)

    def _open(self) -> _Pipeline:
        rs, c = self.rs, self.cfg
        conf = rs.config()
        if c.serial:
            conf.enable_device(c.serial)
        conf.enable_stream(rs.stream.depth, c.width, c.height, rs.format.z16, c.fps)
        conf.enable_stream(rs.stream.color, c.width, c.height, rs.format.bgr8, c.fps)
        pipe = rs.pipeline()
        try:
            profile = pipe.start(conf)
        except RuntimeError as exc:
            raise DeviceError(f"RealSense pipeline did not start: {exc}") from None
        return _Pipeline(pipe, profile)

    def _on_closed(self) -> None:
        self.time.reset()

    def _session(self, p: _Pipeline) -> None:
        rs = self.rs
        dev = p.profile.get_device()
        scale_mm = dev.first_depth_sensor().get_depth_scale() * 1000.0
        info = rs.camera_info
        self.stats.connected(f"{dev.get_info(info.name)} fw {dev.get_info(info.firmware_version)}")
        align = rs.align(rs.stream.color) if self.cfg.align_to_color else None
        while not self.stopping:
            try:
                frames = p.pipe.wait_for_frames(int(self.cfg.timeout_s * 1000))
            except RuntimeError as exc:
                raise DeviceError(f"RealSense: {exc}") from None
            if align is not None:
                frames = align.process(frames)
            depth, color = frames.get_depth_frame(), frames.get_color_frame()
            if not depth or not color:
                self.stats.malformed_packet("frameset without depth or colour")
                continue
            self._deliver(self._frame(depth, color, scale_mm))

    def _frame(self, depth: Any, color: Any, scale_mm: float) -> RGBDFrame:
        import cv2

        d = np.asanyarray(depth.get_data())
        depth_mm = d if scale_mm == 1.0 else np.clip(d * scale_mm, 0, 65535).astype(np.uint16)
        bgr = np.asanyarray(color.get_data())
        ok, jpg = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, self.cfg.jpeg_quality])
        if not ok:
            raise DeviceError("JPEG encoding of a colour frame failed")
        intr = color.profile.as_video_stream_profile().get_intrinsics()
        stamp = self.time.map(color.get_timestamp(), self.clock.now_ns())
        return RGBDFrame(
            header=Header(stamp, self.cfg.frame, self.robot),
            width=int(intr.width),
            height=int(intr.height),
            rgb_jpeg=jpg.tobytes(),
            depth_mm=np.ascontiguousarray(depth_mm, np.uint16),
            fx=float(intr.fx),
            fy=float(intr.fy),
            cx=float(intr.ppx),
            cy=float(intr.ppy),
            mount=Pose2D(*self.cfg.mount),
            mount_height_m=self.cfg.mount_height_m,
        )
