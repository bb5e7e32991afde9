"""Timed elastic band: the declared sparsity holds every non-zero of the true Jacobian; in closed
loop the commands respect the velocity and acceleration limits, the robot keeps its distance from
obstacles and more from people, and reaches the local goal."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.nav.core_teb import TebParams, TimedElasticBand, limit_command, scaled
from shared.distance_field import DistanceField

RES = 0.05
ORIGIN = (-1.0, -3.0)


def field_with(points_xy=()) -> DistanceField:
    obs = np.zeros((120, 160), bool)
    for x, y in points_xy:
        obs[int((y - ORIGIN[1]) / RES), int((x - ORIGIN[0]) / RES)] = True
    return DistanceField.from_mask(obs, RES, ORIGIN)


def drive(
    cfg: TebParams,
    field: DistanceField,
    people=(),
    steps: int = 70,
    dt: float = 0.1,
    goal=(4.0, 0.0, 0.0),
):
    teb = TimedElasticBand(cfg)
    path = np.column_stack([np.linspace(0, goal[0], 41), np.zeros(41)])
    pose = np.array([0.0, 0.0, 0.0])
    v = w = 0.0
    log = []
    ppl = np.array(people, float).reshape(-1, 4)
    for k in range(steps):
        now_people = ppl.copy()
        now_people[:, :2] += ppl[:, 2:] * k * dt
        r = teb.step(pose, (v, w), goal, path, field, now_people)
        v_new, w_new = limit_command(r.v_mps, r.w_rps, v, w, cfg, dt)
        log.append((pose.copy(), v_new, w_new, r))
        v, w = v_new, w_new
        pose = pose + np.array(
            [
                v * math.cos(pose[2] + w * dt / 2) * dt,
                v * math.sin(pose[2] + w * dt / 2) * dt,
                w * dt,
            ]
        )
        if math.hypot(pose[0] - goal[0], pose[1] - goal[1]) < 0.3:
            break
    return log, pose


def solved_band(cfg, obstacles, people) -> TimedElasticBand:
    """A band after one cycle past ``obstacles`` and ``people`` (its problem kept for checks)."""
    teb = TimedElasticBand(cfg)
    teb.step(
        (0.0, 0.0, 0.1),
        (0.2, 0.0),
        (2.5, 0.3, 0.0),
        np.array([[0.0, 0.0], [1.2, 0.1], [2.5, 0.3]]),
        field_with(obstacles),
        np.array(people, float),
    )
    return teb


@pytest.mark.parametrize(
    "cfg",
    [
        TebParams(),
        TebParams(circle_offsets_m=(0.15, -0.15), circle_radius_m=0.34, min_obstacle_dist_m=0.1),
    ],
)
def test_sparsity_covers_the_true_jacobian(cfg):
    teb = solved_band(cfg, [(1.2, 0.4), (1.3, 0.4)], [[1.5, -0.6, 0.0, 0.3], [2.0, 1.0, -0.2, 0.0]])
    fun, z0, sparsity, _ = teb.last_problem
    z = z0 + np.random.default_rng(0).normal(0, 0.05, z0.size)
    z[-(len(teb.dts)) :] = np.abs(z[-(len(teb.dts)) :]) + 0.1
    f0 = fun(z)
    pattern = sparsity.toarray() > 0
    assert pattern.shape == (f0.size, z.size)
    for j in range(z.size):
        dz = np.zeros_like(z)
        dz[j] = 1e-6
        col = np.abs(fun(z + dz) - f0) > 1e-12
        assert not (col & ~pattern[:, j]).any(), (
            f"variable {j} changes residuals outside the declared sparsity"
        )
    assert pattern.mean() < 0.2  # and it is sparse


@pytest.mark.parametrize(
    "cfg",
    [
        TebParams(),
        TebParams(circle_offsets_m=(0.15, -0.15), circle_radius_m=0.34, min_obstacle_dist_m=0.1),
    ],
)
def test_analytic_jacobian_matches_finite_differences(cfg):
    teb = solved_band(
        cfg,
        [(1.2, 0.4), (1.3, 0.4), (0.6, -0.35)],
        [[1.5, -0.6, 0.0, 0.3], [1.0, 0.5, -0.2, 0.0]],
    )
    fun, z0, _, jac = teb.last_problem
    rng = np.random.default_rng(1)
    m = len(teb.dts)
    for _ in range(3):
        z = z0 + rng.normal(0, 0.05, z0.size)
        z[-m:] = np.abs(z[-m:]) * 0.5 + 0.05  # short intervals: the limit edges are active
        analytic = jac(z).toarray()
        numeric = np.empty_like(analytic)
        for j in range(z.size):
            dz = np.zeros_like(z)
            dz[j] = 1e-7
            numeric[:, j] = (fun(z + dz) - fun(z - dz)) / 2e-7
        assert analytic.shape == numeric.shape
        np.testing.assert_allclose(analytic, numeric, atol=2e-4, rtol=1e-3)
        assert np.count_nonzero(analytic) > 0.3 * np.count_nonzero(np.abs(numeric) > 1e-9)


def test_free_space_commands_within_limits_and_goal_reached():
    cfg = TebParams(v_max_mps=0.5, w_max_rps=0.8, acc_lim_mps2=0.5, acc_lim_w_rps2=1.5)
    log, pose = drive(cfg, field_with(), steps=130)
    vs = np.array([e[1] for e in log])
    ws = np.array([e[2] for e in log])
    assert math.hypot(pose[0] - 4.0, pose[1]) < 0.35
    assert (
        vs.max() <= 0.5 + 1e-9
        and vs.min() >= -cfg.v_back_max_mps - 1e-9
        and np.abs(ws).max() <= 0.8 + 1e-9
    )
    assert np.abs(np.diff(np.concatenate([[0.0], vs]))).max() <= 0.5 * 0.1 + 1e-9
    assert np.abs(np.diff(np.concatenate([[0.0], ws]))).max() <= 1.5 * 0.1 + 1e-9
    assert vs.max() > 0.4  # and it does drive at speed
    band = log[5][3]
    assert (band.dts > 0).all() and len(band.poses) == len(band.dts) + 1


def test_keeps_distance_from_an_obstacle_beside_the_path():
    cfg = TebParams(min_obstacle_dist_m=0.45, inflation_dist_m=0.6)
    pillar = [(2.0 + dx, 0.25 + dy) for dx in (0.0, 0.05) for dy in (0.0, 0.05)]
    log, pose = drive(cfg, field_with(pillar), steps=130)
    d = min(math.hypot(p[0] - 2.02, p[1] - 0.27) for p, *_ in log)
    assert d >= 0.35  # robot radius 0.25 plus margin; the straight path passes 0.25 m from it
    assert pose[0] > 3.5


def test_keeps_more_distance_from_a_person_than_from_an_obstacle():
    cfg = TebParams(min_obstacle_dist_m=0.45, min_people_dist_m=1.0, w_people=60.0)
    log_p, _ = drive(cfg, field_with(), people=[[2.0, 0.3, 0.0, 0.0]], steps=130)
    log_o, _ = drive(cfg, field_with([(2.0, 0.3)]), steps=130)
    d_person = min(math.hypot(p[0] - 2.0, p[1] - 0.3) for p, *_ in log_p)
    d_obstacle = min(math.hypot(p[0] - 2.0, p[1] - 0.3) for p, *_ in log_o)
    assert d_person > d_obstacle + 0.15
    assert d_person >= 0.75


def test_infeasible_when_the_band_runs_into_a_wall():
    wall = [(0.45, y) for y in np.arange(-2.9, 2.9, 0.05)]  # within the checked first poses
    teb = TimedElasticBand(TebParams())
    r = teb.step(
        (0.0, 0.0, 0.0),
        (0.0, 0.0),
        (2.0, 0.0, 0.0),
        np.array([[0.0, 0.0], [2.0, 0.0]]),
        field_with(wall),
        np.zeros((0, 4)),
        robot_radius_m=0.25,
    )
    assert not r.feasible and r.min_obstacle_m < 0.25


def test_limit_command_and_scaling():
    cfg = TebParams(v_max_mps=0.6, acc_lim_mps2=0.5)
    assert limit_command(1.0, 0.0, 0.0, 0.0, cfg, 0.1) == pytest.approx((0.05, 0.0))
    assert limit_command(1.0, 0.0, 0.58, 0.0, cfg, 0.1)[0] == pytest.approx(0.6)
    assert scaled(cfg, 0.5).v_max_mps == pytest.approx(0.3)


def test_turning_to_the_goal_yaw_goes_on_when_the_estimate_jitters_past_the_tolerance():
    """GDC bench: 0.10 m from the spot, turning to face the door, AMCL's estimate moved to 0.13 m
    (tolerance 0.12): the robot turned to face the spot instead, then back, for 17 s."""
    from services.nav.config import NavConfig
    from services.nav.controller import TebController

    drv, field = TebController(NavConfig()), field_with()
    goal, path = (
        (0.0, 0.0, -math.pi / 2),
        np.array([[0.0, -1.0, math.pi / 2], [0.0, 0.0, -math.pi / 2]]),
    )

    def cmd(x: float, y: float, yaw: float):
        return drv.command(
            (x, y, yaw), (0.0, 0.0), path, 1, goal, 0.12, 0.1, field, np.zeros((0, 4)), 1.0, 0.1
        )

    assert cmd(0.0, -0.10, math.pi / 2 - 0.3).phase == "align"
    turning = cmd(-0.08, -0.10, 0.0)  # 0.13 m off now, half-way round
    assert (
        turning.phase == "align" and turning.w_rps < 0 and turning.v_mps == 0.0
    )  # still turning to -pi/2
    drv.reset()
    assert cmd(-0.08, -0.10, 0.0).phase == "align"  # a fresh band keeps the latch ...
    drv.reset(new_goal=True)
    assert (
        cmd(-0.08, -0.10, 0.0).phase == "rotate"
    )  # ... a new goal (the same spot sent again) does not
    cmd(0.0, -0.10, 0.0)
    assert cmd(0.0, -0.30, 0.0).phase != "align"  # really pushed away: drive back to the spot
    assert (
        TebController(NavConfig())
        .command(
            (-0.08, -0.10, 0.0),
            (0.0, 0.0),
            path,
            1,
            goal,
            0.12,
            0.1,
            field,
            np.zeros((0, 4)),
            1.0,
            0.1,
        )
        .phase
        == "rotate"
    )


def test_the_safety_stop_keeps_off_tracked_people_riders_included():
    """Default bench: driving to its spot in a car the robot pushed into a rider standing at
    the back (riders get no proxemic cost while entering; the lidar marks only their legs)."""
    from services.nav.config import NavConfig
    from services.nav.controller import TebController, footprint_body_distance

    assert footprint_body_distance(
        np.array([[0.0, 0.0, 0.0]]), np.array([[0.8, 0.0], [0.0, 0.5]]), 0.3, 0.3
    ) == pytest.approx(0.2)
    assert (
        footprint_body_distance(
            np.array([[0.0, 0.0, math.pi / 4]]), np.array([[0.0, 0.0]]), 0.3, 0.3
        )
        == 0.0
    )
    drv, field = TebController(NavConfig(person_clearance_m=0.3)), field_with()
    rider = np.array([[0.62, 0.0]])  # 0.32 m ahead of the front edge
    assert drv.safe((0.0, 0.0, 0.0), 0.05, 0.0, field)  # no bodies: the costmap alone lets it go
    assert not drv.safe(
        (0.0, 0.0, 0.0), 0.2, 0.0, field, bodies=rider
    )  # 0.26 m in 0.3 s: too close
    assert drv.safe((0.0, 0.0, 0.0), -0.1, 0.0, field, bodies=rider)  # backing away is fine
    assert drv.safe((0.0, 0.0, 0.0), 0.2, 0.0, field, bodies=np.array([[0.0, 1.5]]))
    assert TebController(NavConfig()).safe(
        (0.0, 0.0, 0.0), 0.2, 0.0, field, bodies=rider
    )  # off by default


def test_the_safety_stop_keeps_off_riders_by_default_and_turns_the_long_way_round():
    """A rider beside the robot's front corner in a car: driving on or turning into them is
    refused with the default config; the turn to face the door goes the other way."""
    from services.nav.config import NavConfig
    from services.nav.controller import TebController

    drv, field = TebController(NavConfig()), field_with()
    rider = np.array([[0.35, 0.55]])  # 0.25 m from the front-left corner
    assert not drv.safe((0.0, 0.0, 0.0), 0.0, 0.8, field, riders=rider)  # the corner swings in
    assert drv.safe((0.0, 0.0, 0.0), 0.0, -0.8, field, riders=rider)  # it swings away
    assert drv.safe((0.0, 0.0, 0.0), 0.0, 0.8, field, bodies=rider)  # person test off by default

    def turn_to_yaw(w_now: float):  # reached, to turn left by 1.2 rad
        return drv.command(
            (0.0, 0.0, 0.0), (0.0, w_now), np.array([[0.0, 0.0, 0.0]]), 0, (0.0, 0.0, 1.2),
            0.1, 0.1, field, np.zeros((0, 4)), 1.0, 0.1, riders=rider,
        )  # fmt: skip

    cmd = turn_to_yaw(0.0)
    assert (cmd.phase, cmd.v_mps, cmd.w_rps) == ("align", 0.0, 0.0)  # stops, then turns right
    turns = []
    for _ in range(3):
        cmd = turn_to_yaw(turns[-1] if turns else 0.0)
        turns.append(cmd.w_rps)
    assert all(w < 0.0 for w in turns), turns  # and keeps that way: no alternating


def test_backing_keeps_the_wider_reverse_margin():
    """Behind the robot only the map places the walls: backing keeps ``reverse_margin_m``."""
    from services.nav.config import NavConfig
    from services.nav.controller import TebController

    wall = [(-0.45, y) for y in np.arange(-1.0, 1.0, 0.05)]  # cell centres at x = -0.425
    drv, field = TebController(NavConfig()), field_with(wall)
    # at x = -0.02 the back edge is 0.105 m from them; 0.3 s at 0.15 m/s backing leaves 0.06
    assert drv.safe((-0.02, 0.0, 0.0), 0.1, 0.0, field)  # away from the wall
    assert not drv.safe((-0.02, 0.0, 0.0), -0.15, 0.0, field)  # 0.06 < 0.08
    assert drv.safe((0.1, 0.0, 0.0), -0.15, 0.0, field)  # 0.225 -> 0.18: fine
    forward_margin = TebController(NavConfig(reverse_margin_m=0.03))
    assert forward_margin.safe((-0.02, 0.0, 0.0), -0.15, 0.0, field)  # 0.06 >= 0.03


def test_the_safety_stop_looks_ahead_over_the_longest_recent_cycle_and_the_braking():
    """A command stands until the next one: after a 0.3 s control gap (a replan on a busy
    machine) the stop looks 0.3 s + braking ahead, and a slower command still passes."""
    from services.nav.config import NavConfig
    from services.nav.controller import TebController

    wall = [(0.48, y) for y in np.arange(-1.0, 1.0, 0.05)]  # cell centres 0.175 m ahead
    drv, field = TebController(NavConfig()), field_with(wall)
    pose = (0.0, 0.0, 0.0)
    for k in range(20):  # regular 10 Hz cycles
        drv.note_cycle(int(k * 0.1e9))
    assert drv.stop_horizon_s(0.34) == pytest.approx(0.3)
    assert drv.safe(pose, 0.34, 0.0, field)  # 0.102 m in 0.3 s: 0.073 left
    drv.note_cycle(int(2.2e9))  # 0.3 s since the last cycle
    assert drv.stop_horizon_s(0.34) == pytest.approx(0.3 + 0.17)
    assert not drv.safe(pose, 0.34, 0.0, field)  # 0.16 m: 0.015 left, inside the 0.03 margin
    assert drv.safe(pose, 0.1, 0.0, field)  # 0.035 m in 0.35 s
    for k in range(1, 60):  # the gap leaves the 5 s window
        drv.note_cycle(int(2.2e9 + k * 0.1e9))
    assert drv.safe(pose, 0.34, 0.0, field)


def test_the_safety_stop_counts_the_ground_covered_while_still_slowing_down():
    """At 0.56 m/s a command of 0.34 does not take effect at once: the base brakes to it at
    ``brake_decel_mps2``, so the robot covers 0.157 m before it could stop, not 0.102."""
    from services.nav.config import NavConfig
    from services.nav.controller import TebController

    wall = [(0.48, y) for y in np.arange(-1.0, 1.0, 0.05)]  # cell centres 0.175 m ahead
    drv, field = TebController(NavConfig()), field_with(wall)
    for k in range(20):  # regular 10 Hz cycles
        drv.note_cycle(int(k * 0.1e9))
    pose = (0.0, 0.0, 0.0)
    assert drv.safe(pose, 0.34, 0.0, field)  # as if already at 0.34: 0.073 m left
    assert drv.safe(pose, 0.34, 0.0, field, v_now=0.3)  # speeding up: the same prediction
    assert not drv.safe(pose, 0.34, 0.0, field, v_now=0.56)  # 0.018 m left: inside 0.03
    # the base slows at the same rate towards any speed it cannot reach before the next
    # command: 0.1 covers the same ground, and only a stop is safe
    assert not drv.safe(pose, 0.1, 0.0, field, v_now=0.56)
    assert drv.safe((-0.05, 0.0, 0.0), 0.34, 0.0, field, v_now=0.56)  # 5 cm further back


def _in_the_wall():
    """A wall filling x >= 0.25 and the robot at the origin: its front edge (x = 0.3) 5 cm in,
    as a localisation error of a few cm puts a robot that touched the wall in reality."""
    from services.nav.config import NavConfig
    from services.nav.controller import TebController

    wall = [(x, y) for x in np.arange(0.275, 0.6, 0.05) for y in np.arange(-1.0, 1.0, 0.05)]
    return TebController(NavConfig()), field_with(wall), (0.0, 0.0, 0.0)


def test_a_footprint_inside_a_wall_may_back_out_but_not_go_deeper():
    drv, field, pose = _in_the_wall()
    assert field.depth_at(np.array([[0.3, 0.0], [0.2, 0.0]])) == pytest.approx([0.075, 0.0])
    assert drv.safe(pose, -0.08, 0.0, field)  # out, though clearance stays 0 for a while
    assert drv.safe(pose, -0.1, 0.0, field, v_now=0.0)  # so does the back-up recovery
    assert not drv.safe(pose, 0.08, 0.0, field)  # deeper
    assert not drv.safe(pose, 0.0, 0.5, field)  # turning swings a front corner deeper in


def test_in_a_car_a_footprint_in_contact_stands_still():
    """In a car the riders stand behind the robot, out of the lidar's view: no wiggling there."""
    drv, field, pose = _in_the_wall()
    drv.in_car = True
    assert not drv.safe(pose, -0.08, 0.0, field)
    assert drv.escape(pose, field) == (0.0, 0.0)


def test_wedged_in_a_car_the_escape_never_creeps_backwards():
    """A wall 3 cm ahead of the footprint (not in contact): in the hall the creep that opens the
    clearance most is backwards; in a car, where riders stand unseen behind the robot, only
    forwards or turning (or standing still)."""
    from services.nav.config import NavConfig
    from services.nav.controller import TebController

    wall = [(x, y) for x in np.arange(0.375, 0.7, 0.05) for y in np.arange(-1.0, 1.0, 0.05)]
    drv, field, pose = TebController(NavConfig()), field_with(wall), (0.0, 0.0, 0.0)
    assert drv.escape(pose, field)[0] < 0.0
    drv.in_car = True
    assert drv.escape(pose, field)[0] >= 0.0


def test_wedged_in_a_wall_the_escape_backs_out():
    drv, field, pose = _in_the_wall()
    v, w = drv.escape(pose, field)
    assert v < 0.0
    assert drv.safe(pose, v, w, field)


def test_in_a_car_a_band_that_backs_up_turns_in_place_instead():
    """bench faults seed 300: getting out of car A at floor 7, the band backed the robot up
    0.3 m at up to 0.15 m/s into the car's back wall (3 contacts). In a car the controller keeps
    the band's turn and drops its reverse speed; in the hall the band drives as it says."""
    from services.nav.config import NavConfig
    from services.nav.controller import TebController
    from services.nav.core_teb import TebResult

    path = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    for in_car, backs in ((False, True), (True, False)):
        drv, field = TebController(NavConfig()), field_with()
        drv.in_car = in_car
        drv.teb.step = lambda *a, **k: TebResult(
            -0.12, 0.3, np.zeros((2, 3)), np.ones(1), True, 1.0, 0.0, 1
        )
        vel = (0.0, 0.3)  # (standing, turning: the robot at floor 7 as the band began)
        c = drv.command(
            (0.0, 0.0, 0.0),
            vel,
            path,
            0,
            (2.0, 0.0, 0.0),
            0.1,
            0.1,
            field,
            np.zeros((0, 4)),
            1.0,
            0.1,
        )
        assert (c.v_mps < 0.0) == backs and c.w_rps > 0.0, (in_car, c)
