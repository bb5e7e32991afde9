"""A Hokuyo UTM-30LX-EW / UST-10LX on loopback TCP: a SCIP 2.0 server serving the simulator's scans.

It answers QT, RS, BM, VV, PP, II, TM and GD, and streams MD replies as the simulator feeds it
scans (``feed(ranges_m, t_s)``, at the sim's lidar rate). Its parameters follow the sim's lidar
(beams over the field of view -> ARES, AMIN = 0, AMAX = beams - 1, AFRT the middle step, DMIN /
DMAX the sim's range limits, SCAN = rate * 60 rpm); its 24-bit millisecond clock starts at a random
offset, as a device powered on at some earlier time. A beam without a return is sent as the
error code 1 (below DMIN). ``unplug()`` closes the listening socket and the connection (as
pulling the Ethernet cable resets it); ``plug()`` listens again on the same port;
``corrupt(n)`` damages the next n scan replies (one character each) for the driver's malformed
counter. One client at a time, as the device accepts.
"""

from __future__ import annotations

import logging
import queue
import socket
import threading

import numpy as np

from services.hw_bridge.drivers import codec_scip as scip

log = logging.getLogger("liftnav.hw_bridge.emulators")


class ScipEmulator:
    def __init__(
        self,
        beams: int,
        fov_deg: float,
        rate_hz: float,
        min_range_m: float,
        max_range_m: float,
        host: str = "127.0.0.1",
        port: int = 0,
        clock_offset_ms: int = 0,
        model: str = "UTM-30LX-EW",
    ) -> None:
        ares = int(round(360.0 * (beams - 1) / fov_deg))
        self.params = scip.SensorParams(
            f"{model}(liftnav emulator)",
            int(round(min_range_m * 1000)),
            int(round(max_range_m * 1000)),
            ares,
            0,
            beams - 1,
            (beams - 1) // 2,
            int(round(rate_hz * 60)),
        )
        self.host, self.port = host, port
        self.clock_offset_ms = clock_offset_ms
        self.plugged = False
        self.scans_sent = self.scans_dropped = 0
        self._corrupt = 0
        self._listener: socket.socket | None = None
        self._client: _Client | None = None
        self._lock = threading.Lock()
        self._latest: tuple[np.ndarray, int] | None = None
        self._laser_on = False
        self._last_t_s = 0.0

    # -- power / cable ----------------------------------------------------------------------------
    def plug(self) -> None:
        if self.plugged:
            return
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind((self.host, self.port))
        s.listen(1)
        self.port = s.getsockname()[1]
        self._listener, self.plugged = s, True
        threading.Thread(target=self._accept, args=(s,), name="scip-emulator", daemon=True).start()

    def unplug(self) -> None:
        with self._lock:
            self.plugged = False
            ls, self._listener = self._listener, None
            cl, self._client = self._client, None
        if ls is not None:
            try:
                ls.shutdown(
                    socket.SHUT_RDWR
                )  # wakes the accepting thread: a bare close leaves the port listening
            except OSError:
                pass
            ls.close()
        if cl is not None:
            cl.close()

    close = unplug

    def corrupt(self, n: int = 1) -> None:
        self._corrupt += n

    @property
    def endpoint(self) -> tuple[str, int]:
        return self.host, self.port

    # -- the simulator's side ---------------------------------------------------------------------
    def device_ms(self, t_s: float) -> int:
        return (int(t_s * 1000.0) + self.clock_offset_ms) & 0xFFFFFF

    def feed(self, ranges_m: np.ndarray, t_s: float) -> None:
        """A new scan measured at sim time ``t_s`` (ranges [m], inf = no return)."""
        p = self.params
        mm = np.where(np.isfinite(ranges_m), np.round(np.asarray(ranges_m, float) * 1000.0), 1.0)
        mm = np.clip(mm, 1, p.dmax_mm).astype(np.int64)
        ts = self.device_ms(t_s)
        self._latest, self._last_t_s = (mm, ts), t_s
        cl = self._client
        if cl is None or cl.stream is None:
            return
        cmd = cl.stream
        cl.skip = (cl.skip + 1) % (cmd.interval + 1)
        if cl.skip:
            return
        left = None
        if cmd.scans:
            cl.left -= 1
            left = cl.left
            if cl.left <= 0:
                cl.stream = None
        data = scip.encode_scan_reply(
            cmd, ts, _cluster(mm[cmd.start : cmd.end + 1], cmd.cluster), left
        )
        if self._corrupt > 0:
            self._corrupt -= 1
            i = len(data) // 2
            data = data[:i] + bytes([0x30 + ((data[i] - 0x30 + 1) % 0x40)]) + data[i + 1 :]
        if cl.send(data):
            self.scans_sent += 1
        else:
            self.scans_dropped += 1

    # -- the network side -------------------------------------------------------------------------
    def _accept(self, listener: socket.socket) -> None:
        while True:
            try:
                conn, _ = listener.accept()
            except OSError:
                return  # unplugged
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            with self._lock:
                if not self.plugged:
                    conn.close()
                    return
                old, self._client = self._client, _Client(conn, self)
            if old is not None:
                old.close()

    def answer(self, cl: _Client, ln: bytes) -> bytes:
        """The reply to one command line (without its LF)."""
        p = self.params
        code = ln[:2]
        if code == b"QT":
            cl.stream = None
            self._laser_on = False
            return scip.encode_simple_reply(ln, b"00")
        if code == b"RS":
            cl.stream = None
            self._laser_on = False
            return scip.encode_simple_reply(ln, b"00")
        if code == b"BM":
            was, self._laser_on = self._laser_on, True
            return scip.encode_simple_reply(ln, b"02" if was else b"00")
        if code == b"VV":
            return scip.encode_info(
                ln,
                {
                    "VEND": "Hokuyo Automatic Co.,Ltd.",
                    "PROD": p.model,
                    "FIRM": "1.20.02(emulated)",
                    "PROT": "SCIP 2.0",
                    "SERI": "H0000000",
                },
            )
        if code == b"PP":
            return scip.encode_info(ln, p.to_info())
        if code == b"II":
            ms = self.device_ms(self._now_s())
            return scip.encode_info(
                ln,
                {
                    "MODL": p.model,
                    "LASR": "ON" if self._laser_on else "OFF",
                    "SCSP": f"Initial({p.scan_rpm}[rpm])",
                    "MESM": "Measuring by Normal Mode",
                    "SBPS": "Ethernet 100 [Mbps]",
                    "TIME": scip.encode(ms, 4).decode(),
                    "STAT": "Stable 000 no error.",
                },
            )
        if code == b"TM":
            if ln[2:3] == b"1":
                return (
                    ln
                    + b"\n"
                    + scip.line(b"00")
                    + scip.line(scip.encode(self.device_ms(self._now_s()), 4))
                    + b"\n"
                )
            return scip.encode_simple_reply(ln, b"00")
        if code in (b"MD", b"GD"):
            return self._scan_command(cl, ln)
        return scip.encode_simple_reply(ln, b"0E")

    def _scan_command(self, cl: _Client, ln: bytes) -> bytes:
        p = self.params
        try:
            cmd = scip.parse_scan_command(ln)
        except scip.ScipError:
            return scip.encode_simple_reply(ln, b"01")
        if cmd.start < p.amin or cmd.end > p.amax or cmd.start > cmd.end:
            return scip.encode_simple_reply(ln, b"04")
        self._laser_on = True
        if cmd.code == b"GD":
            if self._latest is None:
                return scip.encode_simple_reply(
                    ln, b"10"
                )  # no scan yet (the laser still warming up)
            mm, ts = self._latest
            return scip.encode_scan_reply(
                cmd, ts, _cluster(mm[cmd.start : cmd.end + 1], cmd.cluster)
            )
        cl.stream, cl.left, cl.skip = cmd, cmd.scans, 0
        return scip.encode_simple_reply(ln, b"00")

    def _now_s(self) -> float:
        return self._last_t_s


def _cluster(mm: np.ndarray, cluster: int) -> np.ndarray:
    """Merge ``cluster`` adjacent steps as the device does: the nearest valid echo."""
    if cluster == 1:
        return mm
    n = len(mm) // cluster * cluster
    tail = mm[n:]
    body = mm[:n].reshape(-1, cluster)
    out = body.min(axis=1)
    return np.concatenate([out, tail.min(keepdims=True)]) if len(tail) else out


class _Client:
    """One TCP connection: a reader thread answering commands, a writer thread draining a short
    queue (a full queue drops the scan: the simulator never blocks on a slow reader)."""

    def __init__(self, conn: socket.socket, emu: ScipEmulator) -> None:
        self.conn, self.emu = conn, emu
        self.stream: scip.ScanCommand | None = None
        self.left = self.skip = 0
        self.q: queue.Queue[bytes | None] = queue.Queue(maxsize=8)
        self._closed = False
        threading.Thread(target=self._read, name="scip-client-read", daemon=True).start()
        threading.Thread(target=self._write, name="scip-client-write", daemon=True).start()

    def send(self, data: bytes) -> bool:
        try:
            self.q.put_nowait(data)
            return True
        except queue.Full:
            return False

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self.stream = None
        try:
            self.conn.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        self.conn.close()
        try:
            self.q.put_nowait(None)
        except queue.Full:
            pass

    def _read(self) -> None:
        buf = b""
        while not self._closed:
            try:
                data = self.conn.recv(4096)
            except OSError:
                break
            if not data:
                break
            buf += data
            while b"\n" in buf:
                ln, buf = buf.split(b"\n", 1)
                ln = ln.rstrip(b"\r")
                if ln:
                    try:
                        self.q.put(self.emu.answer(self, ln), timeout=1.0)
                    except queue.Full:
                        break
        self.close()

    def _write(self) -> None:
        while True:
            data = self.q.get()
            if data is None or self._closed:
                return
            try:
                self.conn.sendall(data)
            except OSError:
                self.close()
                return
