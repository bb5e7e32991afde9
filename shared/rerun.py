"""``liftnav log rerun``: what to rerun and what to feed it, read from the service's declaration
and the log.

A ``RerunPlan`` says, for one service of one robot: the command line it runs with (the one its
run's ``supervisord.conf`` recorded, else the defaults of a deployment; ``--state-dir`` and
``--endpoint`` dropped, ``--set`` overrides added), the keys replayed into it (its declared
``subscribes`` and ``liftnav/sim/clock``), the keys compared (its ``publishes``), the keys it
queries that the harness answers from the log (the latest recorded message on the key), and the
building services started beside it for queries no log can answer (map_mux's floor transforms,
which are only ever served). ``LogFeed`` makes one pass over the log: the inputs from the moment
the recorded service began to hear them (its first Health and the inputs it says it got), the
recorded outputs, and the latched state of the queried keys as of the message being replayed.
"""

from __future__ import annotations

import configparser
import importlib
import shlex
from collections import Counter, defaultdict
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path

from shared import keys
from shared.bus import intersects
from shared.codec import DecodeError, decode
from shared.logtools import decode_logged
from shared.mcaplog import LogMessage, log_files, read_log
from shared.msgs import Clock, Health
from shared.ports import Ports, resolve
from shared.rerun_compare import Sample

SERVICES = ("elevator_monitor", "map_mux", "nav", "people_tracker", "recorder", "task_planner")
# a rerun neither resumes from nor overwrites the run's state
DROPPED_FLAGS = ("--endpoint", "--state-dir")
SYNTH_CLOCK_PERIOD_NS = 20_000_000  # 50 Hz, as `log replay`, for a log with no clock of its own
HEALTH_PERIOD_NS = (
    1_500_000_000  # Health comes once a second; half a second more for a busy machine
)
START_WAIT_NS = (
    30_000_000_000  # inputs held this long at most while looking for the service's first Health
)


class RerunError(ValueError):
    """A rerun that cannot be set up: names the input and the fix."""


def load_spec(service: str):
    if service == "hw_bridge":
        raise RerunError(
            "hw_bridge cannot be rerun: it is the source of the log's sensors and clock "
            "(replay them with `liftnav log replay`)"
        )
    if service not in SERVICES:
        raise RerunError(f"unknown service {service!r}: use one of {', '.join(SERVICES)}")
    return importlib.import_module(f"services.{service}.spec").SPEC


@dataclass(frozen=True)
class RerunPlan:
    service: str
    robot: str
    instance: str
    argv: tuple[str, ...]  # the service's flags, without --endpoint and --use-sim-time
    # key expressions replayed into it (the clock and its commands included)
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]  # key expressions compared (its replies to commands included)
    # answered from the log: latched state, or the recorded reply to a command
    queries: tuple[str, ...]
    providers: tuple[tuple[str, tuple[str, ...]], ...] = ()  # (service, argv) started beside it
    # (recorded request key, the key it queries in the service)
    commands: tuple[tuple[str, str], ...] = ()
    replies: tuple[str, ...] = ()  # recorded replies of another service's commands that it sends
    command_from: str = "defaults"
    records: bool = False  # the recorder: its output is a log, compared with the log it reran over

    def served_key(self, request_key: str) -> str:
        """The queryable a recorded command is sent to ("" when the key is not a command)."""
        return next((served for req, served in self.commands if req == request_key), "")

    @property
    def health_key(self) -> str:
        return keys.health(self.service, self.instance)


def make_plan(
    service: str,
    logs: list[str],
    robot: str = "r1",
    building: str | None = None,
    config: str | None = None,
    sets: list[str] = (),
) -> RerunPlan:  # type: ignore[assignment]
    spec = load_spec(service)
    log_files(logs)  # a missing log fails first, with its name
    recorded, source = recorded_args(logs, service, robot if spec.per_robot else "")
    argv = _strip(recorded) if recorded is not None else _default_args(spec, robot)
    argv = _set_flag(argv, "--config", config)
    argv = _set_flag(argv, "--building", building)
    if spec.per_robot:
        argv = _set_flag(argv, "--robot", robot)
    building_path = _flag(argv, "--building")
    if spec.building == "required" and not building_path:
        raise RerunError(
            f"{service} needs a building: give --building FILE "
            "(the run's supervisord.conf was not found)"
        )
    for item in sets:
        argv += ("--set", item)
    bname = _building_name(building_path) if building_path else ""
    r = resolve(
        spec.ports,
        spec.name,
        robot if spec.per_robot else bname,
        robot if spec.per_robot else "",
        bname,
    )
    providers, replies = [], []
    for q in r.queries:
        if _published_by_someone(q, robot, bname):
            continue
        server = _server_of(q, robot, bname)
        if server is not None and not server.per_robot and server.name != service:
            args, _ = recorded_args(logs, server.name, "")
            argv_p = _strip(args) if args is not None else _default_args(server, robot)
            providers.append((server.name, _set_flag(argv_p, "--building", building_path)))
        elif "*" not in q:  # a command to a robot's service: answered with its recorded replies
            replies.append(keys.served_reply(q))
    served = [k for k in r.serves if "*" not in k]
    commands = tuple((keys.served_request(k), k) for k in served)
    records = service == "recorder"
    return RerunPlan(
        service,
        robot,
        robot if spec.per_robot else bname or service,
        argv,
        (*r.subscribes, *(req for req, _ in commands), keys.sim_clock()),
        (*r.publishes, *(keys.served_reply(k) for k in served)),
        r.queries,
        tuple(dict.fromkeys(providers)),
        commands,
        tuple(replies),
        source,
        records,
    )


def recording_into(plan: RerunPlan, folder: Path) -> RerunPlan:
    """The recorder's plan writing into ``folder`` (never into the log it reruns over)."""
    return (
        replace(plan, argv=_set_flag(plan.argv, "--output-dir", str(folder)))
        if plan.records
        else plan
    )


def read_recording(folder: Path, exclude: list[str]) -> dict[str, list[Sample]]:
    """A rerun recorder's log as samples per key (its own Health left out)."""
    out: dict[str, list[Sample]] = defaultdict(list)
    for m in read_log(folder, exclude=exclude):
        msg = decode_logged(m)
        out[m.key].append(
            Sample(
                m.log_time_ns,
                msg.header.stamp_ns if msg is not None else 0,
                msg if msg is not None else m.data,
            )
        )
    return out


def check_flags(service: str, argv: tuple[str, ...]) -> None:
    """The service's flags, config and building load as the service would load them (else one
    RerunError naming the problem), before anything is started."""
    from shared.service import configure

    try:
        configure(load_spec(service), list(argv))
    except SystemExit:
        raise RerunError(f"{service}: bad flags {' '.join(argv)} (see the message above)") from None
    except (ValueError, OSError) as exc:
        raise RerunError(f"{service}: {str(exc).splitlines()[0]}") from None


# -- the recorded command line -------------------------------------------------------------------
def recorded_args(logs: list[str], service: str, robot: str) -> tuple[tuple[str, ...] | None, str]:
    """The service's flags as the run's supervisord.conf started it (beside the log folder, or in
    its ``run/``), and where they came from."""
    for conf in _conf_candidates(logs):
        parser = configparser.RawConfigParser(strict=False, interpolation=None)
        try:
            parser.read(conf)
        except configparser.Error:
            continue
        for section in parser.sections():
            words = shlex.split(parser.get(section, "command", fallback=""))
            if f"services.{service}" not in words:
                continue
            args = tuple(words[words.index(f"services.{service}") + 1 :])
            if robot and _flag(args, "--robot") not in (robot, None):
                continue
            return args, str(conf)
    return None, "defaults"


def _conf_candidates(logs: list[str]) -> Iterator[Path]:
    seen: set[Path] = set()
    for p in map(Path, logs):
        folder = (p if p.is_dir() else p.parent).resolve()
        for d in (folder, folder.parent, folder.parent / "run", folder / "run"):
            conf = d / "supervisord.conf"
            if conf.is_file() and conf not in seen:
                seen.add(conf)
                yield conf


def _default_args(spec, robot: str) -> tuple[str, ...]:
    out: tuple[str, ...] = ("--config", f"deploy/params/{spec.name}.yaml")
    return (*out, "--robot", robot) if spec.per_robot else out


def _strip(args: tuple[str, ...]) -> tuple[str, ...]:
    out: list[str] = []
    skip = False
    for a in args:
        if skip:
            skip = False
        elif a in DROPPED_FLAGS:
            skip = True
        elif a != "--use-sim-time":
            out.append(a)
    return tuple(out)


def _flag(args: tuple[str, ...], name: str) -> str | None:
    for i, a in enumerate(args[:-1]):
        if a == name:
            return args[i + 1]
    return None


def _set_flag(args: tuple[str, ...], name: str, value: str | None) -> tuple[str, ...]:
    if value is None:
        return args
    out = list(args)
    for i, a in enumerate(out[:-1]):
        if a == name:
            out[i + 1] = value
            return tuple(out)
    return (*out, name, value)


def _building_name(path: str) -> str:
    from shared.building import BuildingError, load_building

    try:
        return load_building(path).name
    except (BuildingError, OSError) as exc:
        raise RerunError(f"--building {path}: {str(exc).splitlines()[0]}") from None


def _specs():
    return [importlib.import_module(f"services.{s}.spec").SPEC for s in (*SERVICES, "hw_bridge")]


def _published_by_someone(expr: str, robot: str, building: str) -> bool:
    """Whether a service publishes keys of ``expr`` (so a log can hold them)."""
    return any(intersects(expr, k) for s in _specs() for k in _ports(s, robot, building).publishes)


def _server_of(expr: str, robot: str, building: str):
    return next(
        (
            s
            for s in _specs()
            if any(intersects(expr, k) for k in _ports(s, robot, building).serves)
        ),
        None,
    )


def _ports(spec, robot: str, building: str):
    try:
        return resolve(spec.ports, spec.name, robot or spec.name, robot, building)
    except ValueError:  # a building key of a run without a building: that service is not in it
        return resolve(Ports(), spec.name, spec.name)


# -- the log, in one pass ------------------------------------------------------------------------
@dataclass
class LogFeed:
    """The plan's inputs from the log (``events()``), the recorded outputs and latched state."""

    plan: RerunPlan
    logs: list[str]
    until_s: float | None = None  # only this much of the log (from its start)
    recorded: dict[str, list[Sample]] = field(default_factory=lambda: defaultdict(list))
    latched: dict[str, bytes] = field(default_factory=dict)
    log_start_ns: int = 0  # the log's first message (times in reports count from it)
    first_ns: int = 0  # the first message replayed or compared
    start_ns: int = 0  # when the recorded service began to hear its inputs (listening_since)
    last_ns: int = 0
    last_health_ns: int = 0  # the recorded service's last Health: it stopped within a second of it
    has_clock: bool = False
    inputs: int = 0
    skipped_before_start: int = 0
    # the recorded replies, per command key
    replies: dict[str, list[bytes]] = field(default_factory=lambda: defaultdict(list))
    replies_used: dict[str, set[int]] = field(default_factory=lambda: defaultdict(set))
    # commands the service sent that the log has no reply to
    unanswered: list[str] = field(default_factory=list)
    inputs_by_key: Counter[str] = field(default_factory=Counter)
    last_health: Health | None = None

    def __post_init__(self) -> None:
        log_files(self.logs)  # a missing file or folder fails now, with its name
        self.log_start_ns = getattr(_first(self.logs, None), "log_time_ns", 0)
        self.has_clock = _first(self.logs, [keys.sim_clock()]) is not None
        if self.plan.replies:  # a few dozen goals at most, read ahead: a reply follows its request
            for m in read_log(self.logs, keys=list(self.plan.replies)):
                self.replies[m.key].append(m.data)

    def reply_for(self, key: str, request: bytes) -> bytes | None:
        """The recorded reply to a command on ``key``: the first unused one for the same goal id,
        else the next unused one; None (and counted) when the log holds none."""
        recorded, used = self.replies.get(keys.served_reply(key), []), self.replies_used[key]
        goal = _goal_id(request)
        free = [i for i in range(len(recorded)) if i not in used]
        pick = next((i for i in free if _goal_id(recorded[i]) == goal), free[0] if free else None)
        if pick is None:
            self.unanswered.append(key)
            return None
        used.add(pick)
        return recorded[pick]

    def _kind(self, key: str) -> tuple[bool, bool, bool]:
        p = self.plan
        return (
            any(intersects(key, k) for k in p.inputs),
            any(intersects(key, k) for k in p.outputs),
            any(intersects(key, k) for k in p.queries),
        )

    def events(self) -> Iterator[LogMessage]:
        """Input messages (the log's clock among them; a synthetic one at 50 Hz when the log has
        none) in log order, from the recorded service's start on."""
        wanted = [*self.plan.inputs, *self.plan.outputs, *self.plan.queries, self.plan.health_key]
        held: list[LogMessage] = []
        next_clock = 0
        for m in read_log(self.logs, keys=wanted):
            if m.log_time_ns < self.last_ns:  # receive times of two recorder threads, a hair apart
                m = replace(m, log_time_ns=self.last_ns)
            t = m.log_time_ns
            if self.until_s is not None and t > self.log_start_ns + self.until_s * 1e9:
                break
            self.first_ns = self.first_ns or t
            if not self.start_ns and held and t - self.first_ns > START_WAIT_NS:
                self.start_ns = self.first_ns  # no Health of the service: it was up before the log
            self.last_ns = t
            if m.key == self.plan.health_key:
                self._on_health(m, held)
                if self.start_ns:
                    yield from self._release(held)
                    held = []
                continue
            is_input, is_output, is_query = self._kind(m.key)
            if is_output or (self.plan.records and is_input):
                self._record(m)
            if is_query:
                self.latched[m.key] = m.data
            if not is_input:
                continue
            if not self.has_clock:
                next_clock = next_clock or t
                while next_clock <= t:
                    held.append(_clock_message(next_clock))
                    next_clock += SYNTH_CLOCK_PERIOD_NS
            held.append(m)
            if self.start_ns:
                yield from self._release(held)
                held = []
        self.start_ns = self.start_ns or self.first_ns
        yield from self._release(held)

    def _release(self, held: list[LogMessage]) -> Iterator[LogMessage]:
        for m in held:
            if m.log_time_ns < self.start_ns:
                self.skipped_before_start += 1
                continue
            if m.key != keys.sim_clock():
                self.inputs += 1
                self.inputs_by_key[m.key] += 1
            yield m

    @property
    def end_ns(self) -> int | None:
        """When the recorded service stopped (its last Health and one period), if the log says."""
        return self.last_health_ns + HEALTH_PERIOD_NS if self.last_health_ns else None

    def _on_health(self, m: LogMessage, held: list[LogMessage]) -> None:
        try:
            h = decode(m.data, Health, m.key)
        except DecodeError:
            return
        self.last_health_ns, self.last_health = m.log_time_ns, h
        if not self.start_ns:
            inputs = {k for k in h.msgs_in if self._kind(k)[0] and not self.plan.served_key(k)}
            self.start_ns = listening_since(h, m.log_time_ns, held, self.first_ns, inputs)

    def heard(self) -> dict[str, dict[str, int | None]]:
        """Per input key: messages replayed, and how many the recorded service said it got (its
        last Health): fewer means it missed some (a slow subscriber's dropped samples)."""
        got = self.last_health.msgs_in if self.last_health is not None else {}
        return {
            k: {"replayed": n, "recorded_service_got": got.get(k)}
            for k, n in sorted(self.inputs_by_key.items())
        }

    def _record(self, m: LogMessage) -> None:
        msg = decode_logged(m)
        stamp = msg.header.stamp_ns if msg is not None else 0
        self.recorded[m.key].append(
            Sample(m.log_time_ns, stamp, msg if msg is not None else m.data)
        )


def listening_since(
    health: Health, health_ns: int, before: list[LogMessage], first_ns: int, inputs: set[str]
) -> int:
    """When a service began to hear its inputs, from its first Health (``health_ns``) and the
    inputs logged before it: it had got ``msgs_in[key]`` of them, so it heard that key from the
    n-th last one on (a service subscribes in its build or at activation, maybe long after its
    process started: its uptime says less). The earliest over its keys, none heard: from its
    first Health; the log's start when it had got more than the log holds (up before the log)."""
    start = health_ns
    for key in inputs:
        n = health.msgs_in[key]
        times = [m.log_time_ns for m in before if m.key == key]
        if n > len(times):
            return first_ns
        if n:
            start = min(start, times[-n])
    return max(first_ns, start)


def _first(logs: list[str], keys_: list[str] | None) -> LogMessage | None:
    messages = read_log(logs, keys=keys_)
    try:
        return next(messages, None)
    finally:
        messages.close()


def _goal_id(payload: bytes) -> str:
    from shared.codec import decode_any

    try:
        return str(getattr(decode_any(payload), "goal_id", ""))
    except DecodeError:
        return ""


def _clock_message(t_ns: int) -> LogMessage:
    from shared.codec import encode
    from shared.msgs import Header

    return LogMessage(
        keys.sim_clock(), t_ns, t_ns, "Clock/1", encode(Clock(header=Header(stamp_ns=t_ns)))
    )


class SimTime:
    """The log's clock as a service with ``--use-sim-time`` reads it (``shared.clock.SimClock``):
    the last Clock message, advanced at its real-time factor for at most 0.1 s; 0 before one."""

    def __init__(self, max_extrapolation_s: float = 0.1) -> None:
        self.last_ns = 0
        self.at_log_ns = 0
        self.rtf = 1.0
        self.max_ns = int(max_extrapolation_s * 1e9)

    def on_clock(self, m: LogMessage) -> None:
        try:
            c = decode(m.data, Clock, m.key)
        except DecodeError:
            return
        stamp = c.header.stamp_ns
        if stamp < self.last_ns - 1_000_000_000:
            self.last_ns = stamp  # the log's clock went back (a restarted simulator): follow it
        self.last_ns, self.at_log_ns, self.rtf = (
            max(self.last_ns, stamp),
            m.log_time_ns,
            c.real_time_factor,
        )

    def at(self, log_ns: int) -> int:
        if not self.last_ns:
            return 0
        return self.last_ns + min(int((log_ns - self.at_log_ns) * self.rtf), self.max_ns)
