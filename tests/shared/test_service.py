"""The service runner (shared/service.py): flags, config, lifecycle phases and fault handling,
on an InMemoryBus (no router, no processes)."""

from __future__ import annotations

import threading
from dataclasses import dataclass

import pytest

from shared import keys
from shared.bus import InMemoryBus
from shared.codec import decode, encode
from shared.config import need
from shared.msgs import Health, Twist
from shared.node import Node
from shared.ports import Ports, UndeclaredKey
from shared.service import Flag, ServiceSpec, run_service


@dataclass(frozen=True)
class Gains:
    k_p: float = 1.0
    k_d: float = 0.0


@dataclass(frozen=True)
class ToyConfig:
    gains: Gains = Gains()
    label: str = "toy"
    fail_ticks: int = 0  # ticks that raise (from the first)
    stop_after: int = 3

    def __post_init__(self) -> None:
        need(self.stop_after >= 1, "toy", "stop_after", self.stop_after, "use 1 or more")


EVENTS: list[str] = []
CONTEXTS: list = []


class Toy:
    def __init__(self, ctx) -> None:
        self.ctx, self.ticks = ctx, 0
        self.node = Node.for_spec(SPEC, ctx.bus, ctx.robot, ctx.clock)
        self.node.subscribe(keys.cmd_vel(ctx.robot), Twist, self._on_cmd)
        EVENTS.append("configure")
        CONTEXTS.append(ctx)

    def _on_cmd(self, key: str, msg: Twist) -> None:
        raise RuntimeError("a bug in a callback")

    def activate(self) -> None:
        self.node.activate()
        EVENTS.append("activate")

    def tick(self) -> None:
        self.ticks += 1
        EVENTS.append("tick")
        if self.ticks <= self.ctx.config.fail_ticks:
            raise ValueError(f"tick {self.ticks} failed")
        self.node.publish(keys.nav_status(self.ctx.robot), Twist())  # declared below
        self.node.tick(force=True)
        if self.ticks >= self.ctx.config.stop_after + self.ctx.config.fail_ticks:
            self.ctx.stop.set()

    def close(self) -> None:
        EVENTS.append("close")
        self.node.close()


def build(ctx) -> Toy:
    return Toy(ctx)


SPEC = ServiceSpec(
    name="toy",
    summary="a service for the runner's tests",
    config="tests.shared.test_service:ToyConfig",
    build="tests.shared.test_service:build",
    ports=Ports(subscribes=(keys.cmd_vel,), publishes=(keys.nav_status,)),
    flags=(Flag("--label", "the toy's label", field="label"),),
    period_s=0.0,
    max_failed_ticks=5,
)


def _run(argv, net=None):
    EVENTS.clear()
    CONTEXTS.clear()
    net = net or InMemoryBus.Network()
    return run_service(SPEC, argv, connect=lambda endpoint, name, stop: InMemoryBus(net))


def test_flags_config_and_the_phases_in_order(tmp_path):
    cfg = tmp_path / "toy.yaml"
    cfg.write_text("gains: {k_p: 2.0}\nstop_after: 2\n")
    assert (
        _run(["--config", str(cfg), "--robot", "r7", "--set", "gains.k_d=0.5", "--label", "L"]) == 0
    )
    assert EVENTS == ["configure", "activate", "tick", "tick", "close"]
    ctx = CONTEXTS[0]
    assert ctx.config == ToyConfig(gains=Gains(2.0, 0.5), label="L", stop_after=2)
    assert ctx.robot == ctx.instance == "r7"
    assert ctx.ports.subscribes == ("liftnav/r7/cmd/vel",) and ctx.ports.publishes == (
        "liftnav/r7/nav/status",
    )


@pytest.mark.parametrize(
    "argv, says",
    [
        (["--set", "gains.k_i=1"], "gains.k_i: unknown field (fix: use one of k_d, k_p)"),
        (["--set", "stop_after=0"], "toy config: stop_after: 0 is invalid (fix: use 1 or more)"),
        (["--set", "label"], "write FIELD=VALUE"),
        (["--endpoint", "127.0.0.1:7447"], "invalid zenoh endpoint"),
        (["--robot", "r/1"], "invalid robot id"),
        (["--config", "/nonexistent/toy.yaml"], "toy config not found"),
    ],
)
def test_bad_config_or_flags_exit_2_with_one_line(capsys, argv, says):
    assert _run(argv) == 2
    err = capsys.readouterr().err.strip()
    assert says in err and len(err.splitlines()) == 1 and EVENTS == []


def test_a_failing_tick_is_counted_and_the_service_goes_on():
    net = InMemoryBus.Network()
    health: list[Health] = []
    InMemoryBus(net).subscribe(
        keys.health("toy", "r1"), lambda k, p: health.append(decode(p, Health, k))
    )
    assert _run(["--set", "fail_ticks=3"], net) == 0
    assert EVENTS.count("tick") == 6 and EVENTS[-1] == "close"
    assert health[-1].tick_errors == 3 and health[-1].status == "ok"


def test_ticks_failing_in_a_row_end_the_service_for_a_restart():
    net = InMemoryBus.Network()
    health: list[Health] = []
    InMemoryBus(net).subscribe(
        keys.health("toy", "r1"), lambda k, p: health.append(decode(p, Health, k))
    )
    assert _run(["--set", "fail_ticks=100"], net) == 1
    assert EVENTS.count("tick") == 5 and EVENTS[-1] == "close"
    assert health[-1].status == "error" and "5 ticks failed in a row" in health[-1].detail


def test_a_callback_exception_is_counted_not_raised():
    net = InMemoryBus.Network()
    bus = InMemoryBus(net)
    node = Node.for_spec(SPEC, bus, "r1")
    node.subscribe(keys.cmd_vel("r1"), Twist, lambda k, m: 1 / 0)
    InMemoryBus(net).publish(keys.cmd_vel("r1"), encode(Twist()))
    InMemoryBus(net).publish(keys.cmd_vel("r1"), encode(Twist()))
    assert node.stats.callback_errors == {"liftnav/r1/cmd/vel": 2}


def test_keys_outside_the_declaration_are_refused():
    node = Node.for_spec(SPEC, InMemoryBus(), "r1")
    with pytest.raises(UndeclaredKey, match="toy publishes 'liftnav/r1/cmd/vel'"):
        node.publish(keys.cmd_vel("r1"), Twist())
    with pytest.raises(UndeclaredKey, match="subscribes"):
        node.subscribe(keys.scan("r1"), Twist, lambda k, m: None)
    with pytest.raises(UndeclaredKey, match="liftnav/r2/nav/status"):  # another robot's key
        node.publish(keys.nav_status("r2"), Twist())
    node.publish(keys.nav_status("r1"), Twist())  # declared
    node.tick(force=True)  # its own health needs no declaration


def test_stop_while_waiting_for_the_router_exits_cleanly(capsys):
    stop = threading.Event()
    stop.set()

    def no_router(endpoint, name, stop_):
        raise RuntimeError(f"no zenoh router at {endpoint}")

    assert run_service(SPEC, [], connect=no_router, stop=stop) == 1
    assert "no zenoh router" in capsys.readouterr().err
