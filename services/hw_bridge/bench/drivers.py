"""``liftnav bench drivers --json``: what the device drivers cost and how fast they notice faults.

CPU: each streaming driver runs in this process against its emulator in a child process (so
the emulator's work is not counted) over the real transport -- the Hokuyo over loopback TCP at
40 Hz x 1081 beams (target <= 2 % of a core), the RPLIDAR express scan (8 k samples/s) and the
Kobuki (50 Hz) over ptys -- for ``--seconds``, the main thread polling ``read()`` at 100 Hz as the
bridge does; ``*_cpu_fraction`` = the CPU time of the driver's thread / wall time (its own
clock), ``*_process_cpu_fraction`` = the whole process's (the polling loop included; os.times
counts in 10 ms ticks). The barometer driver is
synchronous: its cost is the CPU time of ``read()`` (one burst I2C read + compensation) at 20 Hz
against the register map (target <= 1 %). Faults: each device unplugged from a streaming state;
``*_down_s`` is the time until the driver's Health says so, ``*_up_s`` the time from the replug
until it is connected again.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np


def add_arguments(parser) -> None:
    parser.add_argument(
        "--seconds", type=float, default=10.0, help="wall seconds per CPU measurement (default 10)"
    )
    parser.add_argument("--beams", type=int, default=1081)
    parser.add_argument("--rate-hz", type=float, default=40.0, help="Hokuyo scan rate (default 40)")


def _cpu_s() -> float:
    t = os.times()
    return t.user + t.system


# -- emulators in a child process ------------------------------------------------------------------
def _child_hokuyo(conn, beams: int, rate_hz: float, seconds: float) -> None:
    from services.hw_bridge.emulators.scip_server import ScipEmulator

    emu = ScipEmulator(beams, 270.0, rate_hz, 0.023, 30.0, clock_offset_ms=123456)
    emu.plug()
    conn.send(emu.port)
    rng = np.random.default_rng(0)
    scans = [rng.uniform(0.1, 29.0, beams) for _ in range(8)]
    t0 = time.monotonic()
    i = 0
    while time.monotonic() - t0 < seconds:
        emu.feed(scans[i % 8], time.monotonic())
        i += 1
        time.sleep(max(0.0, t0 + i / rate_hz - time.monotonic()))
    conn.send(emu.scans_sent)
    emu.close()


def _child_serial(conn, kind: str, path: str, seconds: float) -> None:
    stop = threading.Event()
    if kind == "rplidar":
        from services.hw_bridge.emulators.rplidar_emu import RplidarEmulator, ring_room

        emu = RplidarEmulator(path, ring_room())
        emu.plug()

        def step(t: float) -> None:
            emu.step(t)
    else:
        from services.hw_bridge.emulators.kobuki_emu import KobukiEmulator

        emu = KobukiEmulator(path, lambda v, w: None)
        emu.plug()

        def step(t: float) -> None:
            emu.step(t, 0.3, 0.1, 0.1 * t)

    conn.send(str(emu.path))
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds and not stop.is_set():
        step(time.monotonic() - t0)
        time.sleep(0.01)
    conn.send(emu.packets_sent)
    emu.close()


def _thread_cpu_s(driver) -> float:
    """CPU time of the driver's own thread (its clock: the bench's polling loop is not in it)."""
    return time.clock_gettime(time.pthread_getcpuclockid(driver._thread.ident))


def _measure(driver, seconds: float) -> tuple[float, float, int]:
    """(cpu fraction of the driver's thread, of this whole process, readings) over ``seconds``."""
    n = 0
    t0 = time.monotonic()
    while driver.health().state != "connected" and time.monotonic() - t0 < 10:
        time.sleep(0.05)
    time.sleep(0.5)  # settle (first revolution, time filter)
    c0, w0, d0 = _cpu_s(), time.monotonic(), _thread_cpu_s(driver)
    while time.monotonic() - w0 < seconds:
        if driver.read(0) is not None:
            n += 1
        time.sleep(0.01)
    wall = time.monotonic() - w0
    return (_thread_cpu_s(driver) - d0) / wall, (_cpu_s() - c0) / wall, n


def _cpu_hokuyo(args, out: dict) -> None:
    from services.hw_bridge.drivers.driver_config import HokuyoConfig
    from services.hw_bridge.drivers.hokuyo import HokuyoScip
    from shared.clock import WallClock

    a, b = mp.Pipe()
    p = mp.Process(
        target=_child_hokuyo, args=(b, args.beams, args.rate_hz, args.seconds + 3.0), daemon=True
    )
    p.start()
    port = a.recv()
    d = HokuyoScip(HokuyoConfig(host="127.0.0.1", port=port, rate_hz=args.rate_hz), WallClock())
    d.start()
    frac, proc, n = _measure(d, args.seconds)
    h = d.health()
    d.close()
    p.join(timeout=10)
    out["lidar_hokuyo_cpu_fraction"] = round(frac, 4)
    out["lidar_hokuyo_process_cpu_fraction"] = round(proc, 4)
    out["lidar_hokuyo_scans_per_s"] = round(n / args.seconds, 1)
    out["lidar_hokuyo_beams"] = args.beams
    out["lidar_hokuyo_malformed"] = h.malformed


def _cpu_serial(kind: str, args, out: dict) -> None:
    from services.hw_bridge.drivers.driver_config import KobukiConfig, RplidarConfig
    from shared.clock import WallClock

    path = str(Path(tempfile.mkdtemp(prefix="liftnav-bench-")) / kind)
    a, b = mp.Pipe()
    p = mp.Process(target=_child_serial, args=(b, kind, path, args.seconds + 3.0), daemon=True)
    p.start()
    path = a.recv()
    if kind == "rplidar":
        from services.hw_bridge.drivers.rplidar import Rplidar

        d = Rplidar(RplidarConfig(port=path, mode="express"), WallClock())
    else:
        from services.hw_bridge.drivers.kobuki import KobukiBase

        d = KobukiBase(KobukiConfig(port=path), WallClock())
    d.start()
    frac, proc, n = _measure(d, args.seconds)
    d.close()
    p.join(timeout=10)
    name = "lidar_rplidar" if kind == "rplidar" else "base_kobuki"
    out[f"{name}_cpu_fraction"] = round(frac, 4)
    out[f"{name}_process_cpu_fraction"] = round(proc, 4)
    out[f"{name}_readings_per_s"] = round(n / args.seconds, 1)


def _cpu_barometer(args, out: dict) -> None:
    from services.hw_bridge.drivers import codec_bmp as bmp
    from services.hw_bridge.drivers.bmp import BmpBarometer
    from services.hw_bridge.drivers.driver_config import BmpConfig
    from services.hw_bridge.emulators.bmp_regmap import BmpRegisterMap

    reg = BmpRegisterMap(bmp.CHIP_BMP280, 0x76)
    d = BmpBarometer(BmpConfig(), smbus_factory=lambda bus: reg)
    d.start()
    cpu, n = 0.0, 0
    for i in range(2000):
        reg.step(i / 26.3)
        c0 = time.thread_time()
        if d.read(i) is not None:
            n += 1
        cpu += time.thread_time() - c0
    per_read_s = cpu / 2000
    out["barometer_read_us"] = round(per_read_s * 1e6, 1)
    out["barometer_cpu_fraction_at_20hz"] = round(per_read_s * 20.0, 5)
    out["barometer_readings"] = n


def _faults(out: dict) -> None:
    """Unplug each emulated device and time the driver's Health, then the reconnect."""
    from services.hw_bridge.drivers import codec_bmp as bmp
    from services.hw_bridge.drivers.bmp import BmpBarometer
    from services.hw_bridge.drivers.driver_config import (
        BmpConfig,
        HokuyoConfig,
        KobukiConfig,
        RealSenseConfig,
        RplidarConfig,
    )
    from services.hw_bridge.drivers.hokuyo import HokuyoScip
    from services.hw_bridge.drivers.kobuki import KobukiBase
    from services.hw_bridge.drivers.realsense import RealSenseCamera
    from services.hw_bridge.drivers.rplidar import Rplidar
    from services.hw_bridge.emulators.bmp_regmap import BmpRegisterMap
    from services.hw_bridge.emulators.kobuki_emu import KobukiEmulator
    from services.hw_bridge.emulators.realsense_standin import RealSenseStandIn
    from services.hw_bridge.emulators.rplidar_emu import RplidarEmulator, ring_room
    from services.hw_bridge.emulators.scip_server import ScipEmulator
    from shared.clock import WallClock

    tmp = Path(tempfile.mkdtemp(prefix="liftnav-bench-"))
    clock = WallClock()
    scan = np.full(1081, 5.0)
    img = (
        np.zeros((48, 64, 3), np.uint8),
        np.full((48, 64), 1500, np.uint16),
        (60.0, 60.0, 32.0, 24.0),
    )
    cases = []
    hok = ScipEmulator(1081, 270.0, 40.0, 0.023, 30.0)
    hok.plug()
    cases.append(
        (
            "lidar_hokuyo",
            hok,
            HokuyoScip(HokuyoConfig(host="127.0.0.1", port=hok.port), clock),
            lambda t: hok.feed(scan, t),
        )
    )
    rpl = RplidarEmulator(tmp / "rplidar", ring_room())
    rpl.plug()
    cases.append(
        ("lidar_rplidar", rpl, Rplidar(RplidarConfig(port=str(rpl.path)), clock), rpl.step)
    )
    kob = KobukiEmulator(tmp / "kobuki", lambda v, w: None)
    kob.plug()
    cases.append(
        (
            "base_kobuki",
            kob,
            KobukiBase(KobukiConfig(port=str(kob.path)), clock),
            lambda t: kob.step(t, 0.0, 0.0, 0.0),
        )
    )
    cam = RealSenseStandIn()
    cases.append(
        (
            "camera_realsense",
            cam,
            RealSenseCamera(RealSenseConfig(fps=10), clock, rs=cam.module),
            lambda t: cam.feed(img[0], img[1], img[2], t),
        )
    )
    reg = BmpRegisterMap(bmp.CHIP_BMP280, 0x76)
    cases.append(
        (
            "barometer_bmp280",
            reg,
            BmpBarometer(BmpConfig(), smbus_factory=lambda bus: reg),
            reg.step,
        )
    )
    for name, emu, drv, feed in cases:
        drv.start()
        down, up = _unplug_cycle(emu, drv, feed)
        out[f"{name}_down_s"], out[f"{name}_up_s"] = down, up
        drv.close()
        emu.close()


def _unplug_cycle(emu, drv, feed) -> tuple[float | None, float | None]:
    t0 = time.monotonic()

    def run_until(cond, limit_s: float) -> float | None:
        start = time.monotonic()
        while time.monotonic() - start < limit_s:
            feed(time.monotonic() - t0)
            drv.read(0)  # the barometer reads (and notices) on the bridge's poll
            if cond():
                return time.monotonic() - start
            time.sleep(0.01)
        return None

    run_until(lambda: drv.health().state == "connected" and drv.health().readings > 5, 10.0)
    emu.unplug()
    down = run_until(lambda: drv.health().state != "connected", 5.0)
    emu.plug()
    up = run_until(lambda: drv.health().state == "connected", 10.0)
    return (round(down, 3) if down is not None else None), (
        round(up, 3) if up is not None else None
    )


def run(args) -> dict:
    out: dict = {}
    for what, fn in (
        ("hokuyo", lambda: _cpu_hokuyo(args, out)),
        ("rplidar", lambda: _cpu_serial("rplidar", args, out)),
        ("kobuki", lambda: _cpu_serial("kobuki", args, out)),
        ("barometer", lambda: _cpu_barometer(args, out)),
        ("faults", lambda: _faults(out)),
    ):
        print(f"[bench drivers] {what}", file=sys.stderr, flush=True)
        fn()
    out["targets"] = {
        "lidar_hokuyo_cpu_fraction": 0.02,
        "barometer_cpu_fraction_at_20hz": 0.01,
        "health_within_s": 1.0,
    }
    return out
