"""``liftnav log rerun`` without a router: the plan from the service declarations and the run's
supervisord.conf, and the deterministic (``--step``) rerun of elevator_monitor over a short
recorded log (tests/shared/rerun_log.py): the unchanged service reproduces every output, bit for
bit, and a changed parameter parts from the recording at the moment its scene begins."""

from __future__ import annotations

import json

import pytest

from shared import keys
from shared.cli import main
from shared.codec import decode
from shared.mcaplog import McapLogWriter, read_log
from shared.rerun import LogFeed, RerunError, make_plan, recorded_args
from shared.rerun_compare import compare
from shared.rerun_drive import run_step
from tests.conftest import GDC_BUILDING
from tests.shared.rerun_log import OCCLUDED_FROM_S, SIM_T0_NS, STEP_NS, record_monitor_log

DOOR, FLOOR = keys.elevator_door("r1"), keys.elevator_floor("r1")


@pytest.fixture(scope="module")
def monitor_log(tmp_path_factory):
    return record_monitor_log(tmp_path_factory.mktemp("rerun"))


def _rerun(log_dir, sets=()):
    plan = make_plan("elevator_monitor", [str(log_dir)], sets=list(sets))
    feed = LogFeed(plan, [str(log_dir)])
    out = run_step(plan, feed, log_dir.parent / "step")
    return plan, feed, out, compare(dict(feed.recorded), dict(out.samples), t0_ns=feed.first_ns)


def test_plan_reads_the_run_command_line_and_the_declared_keys(monitor_log):
    plan = make_plan("elevator_monitor", [str(monitor_log)], sets=["debounce_scans=3"])
    assert plan.command_from.endswith("run/supervisord.conf")
    assert "--endpoint" not in plan.argv and "--use-sim-time" not in plan.argv
    assert plan.argv[-4:] == ("--initial-floor", "2", "--set", "debounce_scans=3")
    assert plan.inputs == (
        keys.scan("r1"),
        keys.pressure("r1"),
        keys.nav_pose("r1"),
        keys.task_status("r1"),
        keys.sim_clock(),
    )
    assert plan.outputs == (DOOR, FLOOR) and plan.queries == () and plan.providers == ()


def _empty_log(folder):
    McapLogWriter(folder / "empty.mcap").close()
    return str(folder)


def test_plan_answers_queries_from_the_log_or_a_building_service(tmp_path):
    nav = make_plan("nav", [_empty_log(tmp_path)], building=str(GDC_BUILDING))
    assert nav.queries == (keys.robot_map("r1"), keys.building_transforms("gdc"))
    assert [name for name, _ in nav.providers] == ["map_mux"]  # transforms are only ever served
    planner = make_plan("task_planner", [_empty_log(tmp_path)], building=str(GDC_BUILDING))
    # the mission arrives as a recorded command; nav answers from its recorded replies
    goal = keys.task_goal("r1")
    assert (keys.served_request(goal), goal) in planner.commands and keys.served_request(
        goal
    ) in planner.inputs
    assert keys.served_reply(goal) in planner.outputs
    assert planner.replies == (keys.served_reply(keys.nav_goal("r1")),)


def test_state_dir_and_endpoint_of_the_recorded_command_are_dropped(tmp_path):
    conf = tmp_path / "run" / "supervisord.conf"
    conf.parent.mkdir()
    conf.write_text(
        "[program:nav_r1]\ncommand=/x/python -m services.nav --config deploy/params/nav.yaml "
        "--robot r1 --endpoint tcp/127.0.0.1:7 --building b.yaml --use-sim-time "
        "--initial-pose 1:lobby "
        "--state-dir /x/state\n"
    )
    log = _empty_log(tmp_path / "log")
    args, source = recorded_args([log], "nav", "r1")
    assert source == str(conf) and args is not None
    plan = make_plan("nav", [log], building=str(GDC_BUILDING))
    assert plan.argv == (
        "--config",
        "deploy/params/nav.yaml",
        "--robot",
        "r1",
        "--building",
        str(GDC_BUILDING),
        "--initial-pose",
        "1:lobby",
    )


@pytest.mark.parametrize("service", ["hw_bridge", "camera"])
def test_hw_bridge_and_unknown_services_are_refused(service, tmp_path):
    with pytest.raises(RerunError, match="hw_bridge cannot be rerun|unknown service"):
        make_plan(service, [_empty_log(tmp_path)])


def test_step_rerun_reproduces_every_recorded_output(monitor_log):
    _, feed, out, c = _rerun(monitor_log)
    assert feed.inputs > 0 and out.tick_errors == 0
    assert c["agreement"] == 1.0 and c["recorded"] == c["reproduced"] > 150
    assert c["keys"][DOOR]["pairing"] == "stamp" and c["first_difference"] == {
        DOOR: None,
        FLOOR: None,
    }


def test_step_rerun_is_deterministic(monitor_log):
    runs = [_rerun(monitor_log)[2] for _ in range(2)]
    keys_and_payloads = [[r[0::4] for r in run.raw] for run in runs]
    assert keys_and_payloads[0] == keys_and_payloads[1]  # bit for bit


def test_changed_parameter_parts_at_the_right_time(monitor_log):
    """A person hides 40 % of the door from 2.0 s: the recorded monitor (max_occluded_fraction 0.3)
    says unknown from its second such scan on (debounce 2); with 0.5 the door stays closed."""
    _, feed, _, c = _rerun(monitor_log, ["door.max_occluded_fraction=0.5"])
    first = c["first_difference"][DOOR]
    expected_stamp = SIM_T0_NS + int(OCCLUDED_FROM_S * 1e9) + STEP_NS
    assert (first["stamp_ns"], first["field"], first["recorded"], first["rerun"]) == (
        expected_stamp,
        "state",
        "unknown",
        "closed",
    )
    assert first["t_s"] == pytest.approx(OCCLUDED_FROM_S + STEP_NS / 1e9, abs=1e-3)
    assert c["first_difference"][FLOOR] is None  # the floor monitor does not use that parameter
    assert 0.7 < c["keys"][DOOR]["agreement"] < 1.0


def test_command_writes_report_timeline_and_rerun_log(monitor_log, tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(
        [
            "log",
            "rerun",
            "elevator_monitor",
            str(monitor_log),
            "--step",
            "--diff",
            "--json",
            "--set",
            "door.max_occluded_fraction=0.5",
            "--out",
            str(out),
        ]
    )
    report = json.loads(capsys.readouterr().out)
    assert rc == 1 and report["mode"] == "step" and 0.7 < report["agreement"] < 1.0
    assert report["first_difference"][DOOR]["field"] == "state"
    assert (out / "timeline.png").stat().st_size > 20_000
    assert json.loads((out / "report.json").read_text())["agreement"] == report["agreement"]
    assert {m.key for m in read_log(out / "rerun.mcap")} == {DOOR, FLOOR}


def test_command_errors_are_one_line(monitor_log, capsys):
    assert main(["log", "rerun", "hw_bridge", str(monitor_log)]) == 2
    assert main(["log", "rerun", "elevator_monitor", "/no/such/log"]) == 2
    assert (
        main(
            ["log", "rerun", "elevator_monitor", str(monitor_log), "--step", "--set", "door.nope=1"]
        )
        == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(line.startswith("liftnav: error:") for line in err)
    assert "door.nope" in err[2] or "nope" in err[2]


def test_a_service_hears_from_where_its_first_health_counts():
    """Four scans logged before its first Health, of which it says it got two: it heard from
    the third on; one that got more than the log holds was up before the recorder."""
    from shared.mcaplog import LogMessage
    from shared.msgs import Health
    from shared.rerun import listening_since

    scan = keys.scan("r1")
    before = [LogMessage(scan, t, t, "LaserScan/1", b"") for t in (10, 20, 30, 40)]
    h = Health(msgs_in={scan: 2, keys.nav_goal("r1"): 1})
    assert listening_since(h, 45, before, 5, {scan}) == 30
    assert listening_since(Health(msgs_in={scan: 9}), 45, before, 5, {scan}) == 5
    assert listening_since(Health(), 45, before, 5, set()) == 45


def test_commands_the_service_sends_get_the_recorded_reply_of_their_goal(tmp_path):
    """The planner's nav goals are answered with nav's recorded replies: the one for the same
    goal id first, then the next unused; none left: unanswered, and counted."""
    from shared.codec import encode
    from shared.msgs import NavGoal, NavGoalReply

    goal_key = keys.nav_goal("r1")
    w = McapLogWriter(tmp_path / "log" / "nav.mcap")
    for i, gid in enumerate(("g1", "g2")):
        reply = encode(NavGoalReply(goal_id=gid, accepted=gid == "g2"))
        w.write(keys.served_reply(goal_key), reply, 1000 + i, 0, "NavGoalReply/1")
    w.close()
    plan = make_plan("task_planner", [str(tmp_path / "log")], building=str(GDC_BUILDING))
    feed = LogFeed(plan, [str(tmp_path / "log")])
    ask = lambda gid: feed.reply_for(goal_key, encode(NavGoal(goal_id=gid, floor_id="3")))  # noqa: E731
    assert decode(ask("g2"), NavGoalReply).accepted  # g2's reply, though g1's came first
    assert decode(ask("g7"), NavGoalReply).goal_id == "g1"  # no reply for g7: the next unused
    assert ask("g1") is None and feed.unanswered == [goal_key]
