"""A stand-in for ``pyrealsense2`` at the module seam: the subset of its API the RealSense driver
uses (``pipeline``, ``config``, ``stream``, ``format``, ``align``, ``camera_info``, frames with
``get_data`` / ``get_timestamp`` / ``profile.as_video_stream_profile().get_intrinsics()``), serving
the simulator's colour and depth images as a D435 would: depth in device units of 1 mm
(``get_depth_scale() == 0.001``), colour as BGR8, a millisecond hardware clock from a random
offset. The simulator renders depth in the colour camera's geometry, so ``align.process`` here
has nothing to reproject: this stand-in does not test the SDK's alignment, only that the driver
asks for it. ``unplug()`` makes waits fail as the SDK does when a device is pulled (RuntimeError)
and ``pipeline.start`` fail with "No device connected" until ``plug()``.
"""

from __future__ import annotations

import threading
import types

import numpy as np


class _Enum:
    def __init__(self, **kw: int) -> None:
        self.__dict__.update(kw)


stream = _Enum(depth=1, color=2)
format = _Enum(z16=1, bgr8=6, rgb8=5)  # noqa: A001 - pyrealsense2's name
camera_info = _Enum(name=0, serial_number=1, firmware_version=2, product_line=9)
timestamp_domain = _Enum(hardware_clock=0, system_time=1, global_time=2)


class _Intrinsics:
    def __init__(
        self, width: int, height: int, fx: float, fy: float, ppx: float, ppy: float
    ) -> None:
        self.width, self.height, self.fx, self.fy, self.ppx, self.ppy = (
            width,
            height,
            fx,
            fy,
            ppx,
            ppy,
        )


class _Profile:
    def __init__(self, intr: _Intrinsics) -> None:
        self._intr = intr

    def as_video_stream_profile(self) -> _Profile:
        return self

    def get_intrinsics(self) -> _Intrinsics:
        return self._intr


class _Frame:
    def __init__(self, data: np.ndarray, ts_ms: float, intr: _Intrinsics) -> None:
        self._data, self._ts, self.profile = data, ts_ms, _Profile(intr)

    def get_data(self) -> np.ndarray:
        return self._data

    def get_timestamp(self) -> float:
        return self._ts

    def get_frame_timestamp_domain(self) -> int:
        return timestamp_domain.hardware_clock

    def __bool__(self) -> bool:
        return True


class _Frameset:
    def __init__(self, depth: _Frame, color: _Frame) -> None:
        self._d, self._c = depth, color

    def get_depth_frame(self) -> _Frame:
        return self._d

    def get_color_frame(self) -> _Frame:
        return self._c

    def get_timestamp(self) -> float:
        return self._c.get_timestamp()


class _Device:
    def __init__(self, cam: RealSenseStandIn) -> None:
        self._cam = cam

    def get_info(self, what: int) -> str:
        return {
            camera_info.name: "Intel RealSense D435 (liftnav stand-in)",
            camera_info.serial_number: self._cam.serial,
            camera_info.firmware_version: "5.16.0.1",
            camera_info.product_line: "D400",
        }[what]

    def first_depth_sensor(self) -> _Device:
        return self

    def get_depth_scale(self) -> float:
        return 0.001


class _PipelineProfile:
    def __init__(self, cam: RealSenseStandIn) -> None:
        self._dev = _Device(cam)

    def get_device(self) -> _Device:
        return self._dev


class RealSenseStandIn:
    """One camera: the simulator ``feed``s frames; ``module`` is what the driver imports."""

    def __init__(self, serial: str = "000000000001", clock_offset_ms: float = 0.0) -> None:
        self.serial, self.clock_offset_ms = serial, clock_offset_ms
        self.plugged = True
        self.frames_fed = 0
        self.streams: dict[int, tuple[int, int, int, int]] = {}
        self._cv = threading.Condition()
        self._frame: _Frameset | None = None
        self._seq = 0
        self.module = self._module()

    def plug(self) -> None:
        with self._cv:
            self.plugged = True

    def unplug(self) -> None:
        with self._cv:
            self.plugged = False
            self._cv.notify_all()

    def close(self) -> None:
        self.unplug()

    def feed(
        self,
        rgb: np.ndarray,
        depth_mm: np.ndarray,
        intrinsics: tuple[float, float, float, float],
        t_s: float,
    ) -> None:
        """A new frame pair rendered at sim time ``t_s`` (rgb HxWx3, depth [mm])."""
        fx, fy, cx, cy = intrinsics
        h, w = depth_mm.shape
        intr = _Intrinsics(w, h, fx, fy, cx, cy)
        ts = t_s * 1000.0 + self.clock_offset_ms
        fs = _Frameset(
            _Frame(np.ascontiguousarray(depth_mm, np.uint16), ts, intr),
            _Frame(np.ascontiguousarray(rgb[..., ::-1]), ts, intr),
        )
        with self._cv:
            self._frame, self._seq = fs, self._seq + 1
            self.frames_fed += 1
            self._cv.notify_all()

    def _module(self) -> types.SimpleNamespace:
        cam = self

        class config:  # noqa: N801 - pyrealsense2's names
            def __init__(self) -> None:
                self.streams: dict[int, tuple[int, int, int, int]] = {}
                self.serial = ""

            def enable_stream(self, s: int, width: int, height: int, fmt: int, fps: int) -> None:
                self.streams[s] = (width, height, fmt, fps)

            def enable_device(self, serial: str) -> None:
                self.serial = serial

        class pipeline:  # noqa: N801
            def __init__(self) -> None:
                self._seen = 0
                self._running = False

            def start(self, cfg: config | None = None) -> _PipelineProfile:
                if not cam.plugged or (cfg is not None and cfg.serial and cfg.serial != cam.serial):
                    raise RuntimeError("No device connected")
                cam.streams = dict(cfg.streams) if cfg is not None else {}
                self._running, self._seen = True, cam._seq
                return _PipelineProfile(cam)

            def wait_for_frames(self, timeout_ms: int = 5000) -> _Frameset:
                with cam._cv:
                    ok = cam._cv.wait_for(
                        lambda: not cam.plugged or cam._seq > self._seen, timeout_ms / 1000.0
                    )
                    if not cam.plugged:
                        raise RuntimeError(
                            f"Frame didn't arrive within {timeout_ms} (device disconnected)"
                        )
                    if not ok:
                        raise RuntimeError(f"Frame didn't arrive within {timeout_ms}")
                    self._seen = cam._seq
                    return cam._frame  # type: ignore[return-value]

            def stop(self) -> None:
                if not self._running:
                    raise RuntimeError("stop() cannot be called before start()")
                self._running = False

        class align:  # noqa: N801
            def __init__(self, to: int) -> None:
                self.to = to

            def process(self, frames: _Frameset) -> _Frameset:
                return frames  # depth is rendered in the colour camera's geometry already

        return types.SimpleNamespace(
            pipeline=pipeline,
            config=config,
            align=align,
            stream=stream,
            format=format,
            camera_info=camera_info,
            timestamp_domain=timestamp_domain,
        )
