"""The two ways ``liftnav log rerun`` runs a service over its log.

- ``run_process`` (the default): the service as its own process (``python -m services.<name>``
  with the run's flags, ``--use-sim-time``) on its own router: this harness's zenoh session in
  router mode on a free loopback port. The inputs go out at their recorded spacing, the log's
  clock among them; what the service publishes on its output keys is recorded with the log time
  it stands for. Queries are answered from the log's latched state; building services the plan
  names (map_mux for floor transforms) run beside it as processes.
- ``run_step`` (``--step``): deterministic. The service's own ``build(ctx)`` runs in this
  process on an ``InMemoryBus`` (synchronous delivery) with a ``ManualClock`` set to the log's
  clock at each event; ticks come at the spec's period of log time, between the inputs, in one
  thread. Every input is processed before the next is delivered, as fast as the service goes.
  Two step reruns of a service with no threads of its own publish identical outputs.
"""

from __future__ import annotations

import itertools
import logging
import os
import signal
import subprocess
import sys
import threading
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from shared import keys
from shared.bus import InMemoryBus, intersects
from shared.codec import DecodeError, decode_any, encode
from shared.mcaplog import LogMessage
from shared.rerun import LogFeed, RerunError, RerunPlan, SimTime, load_spec
from shared.rerun_compare import Sample

log = logging.getLogger("liftnav.rerun")
REPO = Path(__file__).resolve().parents[1]
DRAIN_S = 1.0  # outputs still accepted this long after the last input


@dataclass
class RerunOutputs:
    """What the rerun service published, per key, and how the run went."""

    mode: str
    samples: dict[str, list[Sample]] = field(default_factory=lambda: defaultdict(list))
    # key, log ns, stamp, tag, payload
    raw: list[tuple[str, int, int, str, bytes]] = field(default_factory=list)
    wall_s: float = 0.0
    tick_errors: int = 0
    callback_errors: int = 0
    late_s_max: float = 0.0  # how far the replay fell behind the recorded timing (process mode)
    service_log: str = ""
    exit_code: int | None = None

    def add(self, key: str, payload: bytes, t_ns: int) -> None:
        try:
            msg = decode_any(payload, key)
        except DecodeError:
            self.samples[key].append(Sample(t_ns, 0, payload))
            self.raw.append((key, t_ns, t_ns, "", payload))
            return
        self.samples[key].append(Sample(t_ns, msg.header.stamp_ns, msg))
        self.raw.append((key, t_ns, msg.header.stamp_ns, msg.__struct_config__.tag, payload))

    def write_mcap(self, path: Path) -> None:
        """The rerun's outputs as a liftnav log (``liftnav log diff`` compares it with another)."""
        from shared.mcaplog import McapLogWriter

        w = McapLogWriter(path)
        try:
            for key, t, stamp, tag, payload in sorted(self.raw, key=lambda r: r[1]):
                w.write(key, payload, t, stamp, tag)
        finally:
            w.close()


Progress = Callable[[int, int], None]  # (log ns done, inputs so far)
PROGRESS_NS = 10_000_000_000  # a progress line every 10 s of log


def _every(period_ns: int, feed: LogFeed, progress: Progress | None) -> Callable[[int], None]:
    """``report(log ns)``: calls ``progress`` once per ``period_ns`` of log replayed."""
    due = {"next": 0}

    def report(t_ns: int) -> None:
        if progress is None:
            return
        if not due["next"]:
            due["next"] = t_ns + period_ns
        elif t_ns >= due["next"]:
            due["next"] += period_ns
            progress(t_ns - feed.start_ns, feed.inputs)

    return report


# -- deterministic, in this process ---------------------------------------------------------------
class _TapBus(InMemoryBus):
    """The service's bus: everything it publishes also goes to ``tap`` (outputs are told apart
    from the replayed inputs on keys it both reads and writes)."""

    def __init__(self, net: InMemoryBus.Network, tap: Callable[[str, bytes], None]) -> None:
        super().__init__(net)
        self.tap = tap

    def publish(self, key: str, payload, *, drop_ok: bool = False) -> None:
        # map_mux sends pre-encoded maps
        data = payload if isinstance(payload, bytes) else encode(payload)
        self.tap(key, data)
        super().publish(key, data, drop_ok=drop_ok)


def _build(service: str, argv: tuple[str, ...], bus, clock, stop: threading.Event):
    from shared.service import configure, load_object, make_context

    spec = load_spec(service)
    try:
        args, cfg, building = configure(spec, list(argv))
    except SystemExit:
        raise RerunError(f"{service}: bad flags {' '.join(argv)} (see the message above)") from None
    except (ValueError, OSError) as exc:
        raise RerunError(f"{service}: {str(exc).splitlines()[0]}") from None
    ctx = make_context(spec, args, cfg, building, bus, clock, stop)
    try:
        svc = load_object(spec.build)(ctx)
    except (ValueError, OSError) as exc:
        raise RerunError(f"{service}: {str(exc).splitlines()[0]}") from None
    return svc, max(int(spec.tick_period_s(cfg) * 1e9), 1_000_000)  # hw_bridge ticks at 0


def run_step(
    plan: RerunPlan, feed: LogFeed, out_dir: Path, progress: Progress | None = None
) -> RerunOutputs:
    """The service in this process; its log lines go to ``out_dir/<service>.log``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{plan.service}.log"
    handler = logging.FileHandler(path, mode="w")
    handler.setFormatter(logging.Formatter(f"%(asctime)s {plan.service} %(levelname)s %(message)s"))
    root = logging.getLogger("liftnav")
    propagate, level = root.propagate, root.level
    root.addHandler(handler)
    root.propagate = False
    root.setLevel(logging.INFO)
    try:
        out = _run_step(plan, feed, progress)
    finally:
        root.removeHandler(handler)
        root.propagate, root.level = propagate, level
        handler.close()
    out.service_log = str(path)
    return out


def _run_step(plan: RerunPlan, feed: LogFeed, progress: Progress | None) -> RerunOutputs:
    from shared.clock import ManualClock

    out = RerunOutputs("step")
    net = InMemoryBus.Network()
    harness = InMemoryBus(net)
    clock = ManualClock(0)
    sim = SimTime()
    now = {"log": 0}
    stop = threading.Event()

    def tap(key: str, data: bytes) -> None:
        if any(intersects(key, k) for k in plan.outputs):
            out.add(key, data, now["log"])

    _serve_from_log(harness, plan, feed)
    started = [
        (_build(name, argv, InMemoryBus(net), clock, stop)[0]) for name, argv in plan.providers
    ]
    for p in started:
        p.activate()
    service, period_ns, next_tick = None, 0, 0
    t_wall = time.perf_counter()
    report = _every(PROGRESS_NS, feed, progress)

    def tick_until(t_ns: int) -> None:
        nonlocal next_tick
        while next_tick <= t_ns:
            now["log"] = next_tick
            clock.set(sim.at(next_tick))
            try:
                service.tick()
            except Exception as exc:  # noqa: BLE001 - counted, as the runner's tick guard does
                out.tick_errors += 1
                if out.tick_errors == 1:
                    log.warning("tick failed: %s: %s", type(exc).__name__, exc)
            next_tick += period_ns

    try:
        for m in feed.events():
            t = m.log_time_ns
            if service is None:
                now["log"] = t
                service, period_ns = _build(plan.service, plan.argv, _TapBus(net, tap), clock, stop)
                service.activate()
                next_tick = t
            tick_until(t)
            now["log"] = t
            if m.key == keys.sim_clock():  # the service's clock; also delivered (the recorder's)
                sim.on_clock(m)
            clock.set(sim.at(t))
            _deliver(harness, plan, m.key, m.data)
            report(t)
        if service is not None:
            tick_until(feed.last_ns + int(DRAIN_S * 1e9))
    finally:
        stop.set()
        for s in (service, *started):
            if s is not None:
                s.close()
    if service is not None:
        out.callback_errors = sum(service.node.stats.callback_errors.values())
    out.wall_s = time.perf_counter() - t_wall
    return out


def _deliver(harness: InMemoryBus, plan: RerunPlan, key: str, data: bytes) -> None:
    """A logged message into the service's bus: published, or a recorded command sent as the
    query it was (the service's reply is an output)."""
    served = plan.served_key(key)
    if served:
        harness.query(served, data)
    else:
        harness.publish(key, data)


def _serve_from_log(bus, plan: RerunPlan, feed: LogFeed):
    """Each declared query answered from the log: a command (a query with a payload) with its
    recorded reply, a read with the latest message recorded on the key (none before one)."""

    def handler(key: str, payload: bytes | None):
        if payload:
            return feed.reply_for(key, payload)
        if "*" not in key:
            return feed.latched.get(key)
        return [(k, v) for k, v in feed.latched.items() if intersects(k, key)]

    return [bus.serve(q, handler) for q in plan.queries]


# -- real timing, as a process on its own router ------------------------------------------------
def run_process(
    plan: RerunPlan,
    feed: LogFeed,
    out_dir: Path,
    progress: Progress | None = None,
    startup_timeout_s: float = 120.0,
) -> RerunOutputs:
    import zenoh

    from shared.bus import ZenohBus, zenoh_config

    out = RerunOutputs("process")
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    bus = ZenohBus(zenoh.open(zenoh_config(mode="router", connect=[], listen=[endpoint])))
    procs: list[subprocess.Popen] = []
    got: list[tuple[str, bytes, float]] = []
    lock = threading.Lock()
    wall0, t0 = time.perf_counter(), feed.start_ns

    def on_sample(sample) -> None:
        with lock:
            got.append((str(sample.key_expr), sample.payload.to_bytes(), time.perf_counter()))

    try:
        subs = [
            bus.session.declare_subscriber(k, on_sample, allowed_origin=zenoh.Locality.REMOTE)
            for k in plan.outputs
        ]
        _serve_from_log(bus, plan, feed)
        events = feed.events()
        first = next(events, None)  # the log read up to the service's start: its latched state then
        for name, argv in plan.providers:
            procs.append(_start(name, (*argv, "--endpoint", endpoint, "--use-sim-time"), out_dir))
            _wait_alive(bus, name, None, procs[-1], startup_timeout_s, out_dir)
        procs.append(
            _start(plan.service, (*plan.argv, "--endpoint", endpoint, "--use-sim-time"), out_dir)
        )
        _wait_alive(bus, plan.service, plan.instance, procs[-1], startup_timeout_s, out_dir)
        _declare_inputs(bus, [k for k in plan.inputs if not plan.served_key(k)])
        replay = itertools.chain([first], events) if first is not None else iter(())
        wall0, t0, out.late_s_max = _replay(bus, feed, replay, progress)
        time.sleep(DRAIN_S)
        out.exit_code = _stop(procs[-1])
        for s in subs:
            s.undeclare()
    finally:
        for p in procs:
            _stop(p)
        bus.close()
    out.wall_s = time.perf_counter() - wall0
    for key, payload, wall in got:
        out.add(key, payload, max(t0, t0 + int((wall - wall0) * 1e9)))
    out.service_log = str(out_dir / f"{plan.service}.log")
    return out


def _declare_inputs(bus, inputs: list[str], timeout_s: float = 3.0) -> None:
    """Publishers of the input keys, declared and matched before the replay: a put on a publisher
    that does not know its subscriber yet is lost. (A key the service does not subscribe, such as
    the camera of a lidar-only tracker, never matches: the wait ends at ``timeout_s``.)"""
    concrete = [k for k in inputs if "*" not in k]
    end = time.monotonic() + timeout_s
    while concrete and time.monotonic() < end:
        concrete = [k for k in concrete if not bus.matching(k)]
        if concrete:
            time.sleep(0.02)


def _replay(
    bus, feed: LogFeed, events: Iterator[LogMessage], progress: Progress | None
) -> tuple[float, int, float]:
    """Publish the feed at its recorded spacing; the wall time and log time it began at, and how
    far it fell behind that spacing at worst [s]."""
    wall0, t0, lateness = 0.0, 0, 0.0
    matched: set[str] = set()
    report = _every(PROGRESS_NS, feed, progress)
    for m in events:
        served = feed.plan.served_key(m.key)
        if m.key not in matched and not served:  # a key first seen (of a wildcard): match it
            matched.add(m.key)
            _declare_inputs(bus, [m.key], timeout_s=1.0)
        if not wall0:
            wall0, t0 = time.perf_counter(), m.log_time_ns
        target = wall0 + (m.log_time_ns - t0) / 1e9
        while (left := target - time.perf_counter()) > 0:
            time.sleep(left - 0.001 if left > 0.0015 else 0)
        lateness = max(lateness, time.perf_counter() - target)
        if served:  # a command answered while the replay goes on; the service records its reply
            threading.Thread(target=bus.query, args=(served, m.data, 10.0), daemon=True).start()
        else:
            bus.publish(m.key, m.data)
        report(m.log_time_ns)
    return wall0 or time.perf_counter(), t0 or feed.start_ns, lateness


def _start(service: str, argv: tuple[str, ...], out_dir: Path) -> subprocess.Popen:
    out_dir.mkdir(parents=True, exist_ok=True)
    with open(out_dir / f"{service}.log", "w") as f:
        return subprocess.Popen(
            [sys.executable, "-m", f"services.{service}", *argv],
            cwd=REPO,
            stdout=f,
            stderr=subprocess.STDOUT,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
            start_new_session=True,
        )


def _wait_alive(
    bus, service: str, instance: str | None, proc: subprocess.Popen, timeout_s: float, out_dir: Path
) -> None:
    pattern = keys.alive(service, instance) if instance else f"{keys.ROOT}/alive/{service}/*"
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if proc.poll() is not None:
            tail = (out_dir / f"{service}.log").read_text().strip().splitlines()[-1:] or [
                "(no output)"
            ]
            raise RerunError(
                f"{service} exited with status {proc.returncode} before it was up: {tail[0]}"
            )
        if bus.alive(pattern, timeout_s=0.5):
            return
        time.sleep(0.1)
    raise RerunError(f"{service} not up after {timeout_s:.0f} s; see {out_dir / f'{service}.log'}")


def _stop(proc: subprocess.Popen) -> int | None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
    return proc.returncode


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
